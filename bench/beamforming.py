"""Beamforming speed on one CPU core: our acoustic and radar maps against pyroomacoustics and acoular.

    python bench/beamforming.py [--frames 64]

Same input frames (6-mic ReSpeaker geometry, 1024 samples at 16 kHz, STFT 512/256, band 0.5-4 kHz, 64 x 32
az/el grid) for every method. Prints figures and one JSON line. pyroomacoustics and acoular are bench-only
extras (pip install 'omnivla[bench]'); when missing the bench says "not installed" and goes on.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"  # one core: must precede numpy's import

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from omnivla.registry import SENSORS  # noqa: E402
from omnivla.sensors.audio_model import ringtone, simulate_sources  # noqa: E402
from omnivla.sensors.beamforming import csm_features  # noqa: E402
from omnivla.sensors.fmcw import fmcw_frame  # noqa: E402

print = functools.partial(print, flush=True)  # noqa: A001  (figures appear as they are measured)


def _rate(fn, n_items: int, min_s: float = 0.5) -> float:
    """Items per second of fn() (which processes n_items), best of repeated runs for at least min_s."""
    fn()
    best, t_end = np.inf, time.perf_counter() + min_s
    while time.perf_counter() < t_end:
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return n_items / best


def machine_gflops() -> float:
    a = np.random.default_rng(0).standard_normal((1024, 1024)).astype(np.float32)
    return _rate(lambda: a @ a, 1) * 2 * 1024**3 / 1e9


def _directions(az_deg: np.ndarray, el_deg: np.ndarray) -> np.ndarray:
    az, el = np.meshgrid(np.deg2rad(az_deg), np.deg2rad(el_deg))
    return np.stack([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)], -1).reshape(-1, 3)


def bench_pyroomacoustics(mics, audio: np.ndarray, out: dict, music: bool) -> None:
    try:
        import pyroomacoustics as pra
        from pyroomacoustics.doa.doa import ModeVector
        from pyroomacoustics.doa.grid import GridSphere
    except ImportError:
        print("pyroomacoustics: not installed (pip install 'omnivla[bench]')")
        out["pyroomacoustics"] = "not installed"
        return
    u = _directions(mics.azimuth_deg, mics.elevation_deg)
    azimuth, colatitude = np.arctan2(u[:, 1], u[:, 0]), np.arccos(np.clip(u[:, 2], -1, 1))
    mic_xyz = np.vstack([mics.element_positions.T, np.zeros(mics.n_mics)])
    stft = []
    for a in audio:
        n_frames = 1 + (len(a) - mics.n_fft) // mics.hop
        idx = np.arange(mics.n_fft)[None] + mics.hop * np.arange(n_frames)[:, None]
        spec = np.fft.rfft(a[idx] * np.hanning(mics.n_fft)[None, :, None], axis=1)  # (F, bins, K)
        stft.append(spec.transpose(2, 1, 0))  # (K, bins, F): pyroomacoustics' layout
    bins = np.flatnonzero(
        (np.fft.rfftfreq(mics.n_fft, 1 / mics.sample_rate) >= 500)
        & (np.fft.rfftfreq(mics.n_fft, 1 / mics.sample_rate) <= 4000)
    )
    res = {}
    for name in ("SRP", "MUSIC") if music else ("SRP",):
        doa = pra.doa.algorithms[name](
            mic_xyz, mics.sample_rate, mics.n_fft, c=mics.speed_of_sound, num_src=1, dim=3, n_grid=16
        )
        # Our exact 64 x 32 directions. Passing azimuth= and colatitude= would make pyroomacoustics build
        # the cartesian product of their unique values (here ~4M directions), so set the grid directly.
        doa.grid = GridSphere(spherical_points=np.vstack((azimuth, colatitude)))
        doa.mode_vec = ModeVector(doa.L, doa.fs, doa.nfft, doa.c, doa.grid)
        # the map only, as for ours: locate_sources' peak search is left out of both
        doa.freq_bins, doa.num_freq, doa.num_snap = bins, len(bins), stft[0].shape[2]
        doa.freq_hz = bins * float(mics.sample_rate) / mics.n_fft

        def maps(doa=doa, n=2):
            for s in stft[:n]:
                doa.grid.set_values(0.0)
                doa._process(s)

        maps(n=1)  # warm-up
        t = time.perf_counter()
        maps(n=2)
        rate = 2.0 / (time.perf_counter() - t)
        res[name] = rate
        print(f"pyroomacoustics {name:6s}: {rate:10.3f} maps/s")
    out["pyroomacoustics_srp_phat_maps_per_s"] = res["SRP"]
    out["pyroomacoustics_music_maps_per_s"] = res.get("MUSIC", "skipped (--no-music)")


def bench_acoular(mics, audio: np.ndarray, out: dict) -> None:
    try:
        import acoular as ac
    except ImportError:
        print("acoular: not installed (pip install 'omnivla[bench]')")
        out["acoular"] = "not installed"
        return
    try:
        ac.config.global_caching = "none"
        u = _directions(mics.azimuth_deg, mics.elevation_deg) * 2.0  # points 2 m away
        grid = ac.ImportGrid(pos=u.T)
        geom = ac.MicGeom(pos_total=np.vstack([mics.element_positions.T, np.zeros(mics.n_mics)]))
        env = ac.Environment(c=mics.speed_of_sound)
        steer = ac.SteeringVector(grid=grid, mics=geom, env=env)

        def one(a):
            ts = ac.TimeSamples(data=a.astype(np.float64), sample_freq=mics.sample_rate)
            ps = ac.PowerSpectra(source=ts, block_size=mics.n_fft, overlap="50%", window="Hanning")
            bb = ac.BeamformerBase(freq_data=ps, steer=steer, r_diag=False)
            return bb.synthetic(2250.0, 3)  # one-third... octave-wide band: 3 = octave around 2.25 kHz

        one(audio[0])  # numba compilation
        t = time.perf_counter()
        one(audio[1])
        rate = 1.0 / (time.perf_counter() - t)
        print(f"acoular BeamformerBase: {rate:10.1f} maps/s (octave band at 2.25 kHz, ~ the same bins)")
        out["acoular_maps_per_s"] = rate
    except Exception as exc:  # an API change in acoular must not stop the bench
        print(f"acoular: failed ({type(exc).__name__}: {exc})")
        out["acoular"] = f"failed: {type(exc).__name__}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=64)
    parser.add_argument("--no-baselines", action="store_true", help="skip pyroomacoustics and acoular")
    parser.add_argument("--no-music", action="store_true", help="skip pyroomacoustics MUSIC")
    args = parser.parse_args()
    try:
        import torch

        torch.set_num_threads(1)
        gpu = torch.cuda.is_available()
    except ImportError:
        gpu = False
    out: dict = {"threads": 1, "gpu": "available" if gpu else "not available"}
    if not gpu:
        print("GPU: not available in this session (CPU figures only)")
    gf = max(machine_gflops(), machine_gflops())
    out["machine_sgemm_gflops"] = gf
    print(f"machine: sgemm {gf:.1f} GFLOP/s (one thread)")

    mics = SENSORS.build("acoustic", geometry="respeaker6", n_samples=1024)
    rng = np.random.default_rng(0)
    wave = ringtone((2000.0, 2800.0, 3600.0), 2048, 16000)
    audio = np.stack(
        [
            simulate_sources(
                mics.element_positions, [(2.0 * _directions([a], [e])[0], wave)], 16000, 1024, 10.0, rng=rng
            )
            for a, e in zip(rng.uniform(-50, 50, args.frames), rng.uniform(-40, 40, args.frames), strict=True)
        ]
    )
    batched = _rate(lambda: mics.maps(audio), len(audio))
    latency = 1.0 / _rate(lambda: mics.preprocess(audio[0]), 1)
    n_frames = 1 + (1024 - mics.n_fft) // mics.hop
    spec = np.fft.rfft(audio[:, :512][:, None].repeat(n_frames, 1).transpose(0, 1, 2, 3), axis=2)
    feats = csm_features(spec[:, :, mics._bins].astype(np.complex64))
    core = _rate(lambda: mics._bf.power(feats), len(audio))
    core_gf = core * mics._bf.flops_per_map() / 1e9
    print(f"acoustic (ours, batched {len(audio)}): {batched:10.1f} maps/s; latency {latency * 1e3:.3f} ms")
    print(
        f"acoustic core w^H R w (rank {mics._bf.rank}): {core:.1f} maps/s = {core_gf:.2f} GFLOP/s = "
        f"{core_gf / gf:.1%} of sgemm"
    )
    out |= {
        "acoustic_maps_per_s_batched": batched,
        "acoustic_latency_ms": latency * 1e3,
        "acoustic_core_fraction_of_sgemm": core_gf / gf,
        "acoustic_core_rank": mics._bf.rank,
    }
    radar = SENSORS.build("mmwave", board="iwr6843isk")
    pts = np.array([[0.1, 0.0, 0.6], [-0.2, 0.05, 0.8]])
    frame = fmcw_frame(
        radar.profile, radar.tx_positions, radar.rx_positions, pts, np.ones(2), snr_db=10.0, rng=rng
    )
    frames = np.stack([frame] * 16)
    r_batched = _rate(lambda: radar.maps(frames), len(frames))
    r_latency = 1.0 / _rate(lambda: radar.preprocess(frame), 1)
    print(
        f"radar IWR6843ISK {radar.raw_shape}, {len(radar.range_bins)} gated bins, 64x32: "
        f"{r_batched:.1f} maps/s batched, {r_latency * 1e3:.3f} ms single frame"
    )
    out |= {"radar_maps_per_s_batched": r_batched, "radar_latency_ms": r_latency * 1e3}
    if args.no_baselines:
        out["baselines"] = "skipped (--no-baselines)"
    else:
        bench_pyroomacoustics(mics, audio, out, not args.no_music)
        bench_acoular(mics, audio, out)
    if isinstance(out.get("pyroomacoustics_srp_phat_maps_per_s"), float):
        phat = SENSORS.build("acoustic", geometry="respeaker6", n_samples=1024, phat=True)
        ours_phat = _rate(lambda: phat.maps(audio), len(audio))
        out["acoustic_phat_maps_per_s_batched"] = ours_phat
        out["speedup_vs_pyroomacoustics_srp_phat"] = ours_phat / out["pyroomacoustics_srp_phat_maps_per_s"]
        print(
            f"ours SRP-PHAT batched: {ours_phat:.1f} maps/s = "
            f"{out['speedup_vs_pyroomacoustics_srp_phat']:.0f}x pyroomacoustics SRP-PHAT"
        )

    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}))


if __name__ == "__main__":
    main()
