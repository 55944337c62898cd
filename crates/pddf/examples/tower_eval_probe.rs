//! Tower networks: Lenth's MLE and Andrews beside pddf's series fit on simulated
//! networks (seeds 1–20, as `pddf evaluate --towers` runs them; `tests/towers.rs`
//! checks other seeds). `cargo run --release -p pddf --example tower_eval_probe`.

fn main() {
    print!("{}", pddf::sim::tower_eval::tower_table(1..21).unwrap());
}
