#!/usr/bin/python3
"""The paper's pseudo-Doppler flowgraph (section III-B) in GNU Radio 3.10: the peer that
`scripts/bench-gnuradio.sh` times against `pddf bearings`.

file source (ci8) -> interleaved char to complex -> frequency-translating FIR filter
(tag to 0 Hz, low-pass, decimate) -> quadrature demodulator -> band-pass ("notch") at the
rotation frequency f_r, a tenth of an FFT bin wide -> FFT of each block -> the f_r bin's
phase, minus the same bin of a cosine at f_r -> float file sink (radians).

Rates follow the rule pddf's `doppler` uses, so both do the same work: the low-pass passes
the staircase's harmonics to (M + 1.5) f_r, the decimation D is the largest divisor of the
rotation M*N leaving fs/D >= 2.5 (M + 1.5) f_r (so every block spans whole rotations), and
the transition band ends where aliases would fall into the pass band. One block per
rotation: ~f_r bearings per second.

Runs under Debian's /usr/bin/python3 (the only Python GNU Radio imports from). Prints one
JSON line: {"seconds": run time of the flowgraph, "samples": ..., "bearings": ...}.
"""

import argparse
import json
import math
import os
import time

from gnuradio import analog, blocks, fft, filter, gr
from gnuradio.fft import window


def design(fs, antennas, dwell):
    rot = antennas * dwell
    f_r = fs / rot
    edge = (antennas + 1.5) * f_r
    d_max = fs / (2.5 * edge)
    d = max(k for k in range(1, rot + 1) if rot % k == 0 and k <= max(d_max, 1))
    fs_out = fs / d
    cutoff = edge + 0.75 * f_r
    trans = max(fs_out - edge - cutoff, 0.1 * f_r)
    return f_r, d, fs_out, cutoff, trans


def biquad_bandpass(nu, bw):
    """RBJ constant-0-dB-peak band-pass at nu cycles/sample, -3 dB width bw cycles/sample."""
    w0 = 2 * math.pi * nu
    q = nu / bw
    alpha = math.sin(w0) / (2 * q)
    a0 = 1 + alpha
    b = [alpha / a0, 0.0, -alpha / a0]
    a = [1.0, -2 * math.cos(w0) / a0, (1 - alpha) / a0]
    return b, a


class PaperFlowgraph(gr.top_block):
    def __init__(self, path, fs, antennas, dwell, offset_hz, out):
        gr.top_block.__init__(self, "pddf paper flowgraph")
        f_r, d, fs_out, cutoff, trans = design(fs, antennas, dwell)
        self.decimation = d
        per_rot = int(round(fs_out / f_r))
        nfft = per_rot
        taps = filter.firdes.low_pass(1.0, fs, cutoff, trans, window.WIN_HAMMING)
        self.ntaps = len(taps)
        src = blocks.file_source(gr.sizeof_char, path, False)
        to_c = blocks.interleaved_char_to_complex(False, 128.0)
        xlate = filter.freq_xlating_fir_filter_ccf(d, taps, offset_hz, fs)
        demod = analog.quadrature_demod_cf(1.0)
        b, a = biquad_bandpass(f_r / fs_out, 0.1 * fs_out / nfft)
        notch = filter.iir_filter_ffd(b, a, False)
        bin_ = 1
        s2v = blocks.stream_to_vector(gr.sizeof_float, nfft)
        dft = fft.fft_vfc(nfft, True, window.rectangular(nfft), False, 1)
        v2s = blocks.vector_to_stream(gr.sizeof_gr_complex, nfft)
        pick = blocks.keep_m_in_n(gr.sizeof_gr_complex, 1, nfft, bin_)
        arg = blocks.complex_to_arg()
        ref = analog.sig_source_f(fs_out, analog.GR_COS_WAVE, f_r, 1.0, 0)
        ref_s2v = blocks.stream_to_vector(gr.sizeof_float, nfft)
        ref_dft = fft.fft_vfc(nfft, True, window.rectangular(nfft), False, 1)
        ref_v2s = blocks.vector_to_stream(gr.sizeof_gr_complex, nfft)
        ref_pick = blocks.keep_m_in_n(gr.sizeof_gr_complex, 1, nfft, bin_)
        ref_arg = blocks.complex_to_arg()
        diff = blocks.sub_ff()
        sink = blocks.file_sink(gr.sizeof_float, out, False)
        sink.set_unbuffered(False)
        self.connect(src, to_c, xlate, demod, notch, s2v, dft, v2s, pick, arg, (diff, 0))
        self.connect(ref, ref_s2v, ref_dft, ref_v2s, ref_pick, ref_arg, (diff, 1))
        self.connect(diff, sink)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", help="ci8 SigMF data file")
    p.add_argument("--sample-rate", type=float, required=True)
    p.add_argument("--antennas", type=int, required=True)
    p.add_argument("--dwell", type=int, required=True)
    p.add_argument("--offset", type=float, required=True, help="tag minus centre frequency, Hz")
    p.add_argument("--out", required=True, help="float32 bearings (radians)")
    a = p.parse_args()
    tb = PaperFlowgraph(a.data, a.sample_rate, a.antennas, a.dwell, a.offset, a.out)
    t = time.perf_counter()
    tb.run()
    secs = time.perf_counter() - t
    samples = os.path.getsize(a.data) // 2
    bearings = os.path.getsize(a.out) // 4
    print(json.dumps({"seconds": secs, "samples": samples, "bearings": bearings,
                      "decimation": tb.decimation, "taps": tb.ntaps}))


if __name__ == "__main__":
    main()
