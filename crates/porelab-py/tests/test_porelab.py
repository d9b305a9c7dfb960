"""The Python package against the command line it shares its stages with.

The physics is verified in the Rust tests (docs/verification.md); here the
package must give the command line's numbers to the last bit, read every
accepted dtype and memory order alike, refuse bad arrays with a clear message,
and behave as a Python library should (GIL released, Ctrl-C, progress,
exceptions, warnings).

The command line binary is PORELAB_BIN, or target/release/porelab of this
repository (built by ``cargo build --release`` or ``cargo test --release``).
"""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import porelab

REPO = Path(__file__).resolve().parents[3]
BIN = Path(os.environ.get("PORELAB_BIN", REPO / "target" / "release" / "porelab"))
VOXEL = 1e-5


def cli(*args, cwd=None):
    """Runs the porelab command line; returns (status, stdout, stderr)."""
    assert BIN.exists(), f"{BIN} is missing: run cargo build --release -p porelab-cli first"
    p = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    return p.returncode, p.stdout, p.stderr


def sc_array(n=24, radius_fraction=0.3):
    """One sphere in a cubic cell of n voxels: the simple-cubic array, [z, y, x], True = solid."""
    z, y, x = np.mgrid[0:n, 0:n, 0:n]
    c = (n - 1) / 2
    return (x - c) ** 2 + (y - c) ** 2 + (z - c) ** 2 <= (radius_fraction * n) ** 2


@pytest.fixture(scope="module")
def sc_cli(tmp_path_factory):
    """The SC array through the command line: the image, its summary and
    trace, and the folder they are in."""
    d = tmp_path_factory.mktemp("sc")
    im = sc_array()
    raw = d / "sc.raw"
    # A raw image is x fastest, then y, then z: the C order of a [z, y, x] array.
    raw.write_bytes(im.astype(np.uint8).tobytes())
    n = im.shape
    code, _, err = cli(
        "flow", "--image", raw, "--dims", f"{n[2]},{n[1]},{n[0]}", "--voxel-size-m", VOXEL,
        "--periodic", "--out", d / "out", "--quiet", "--streamlines", 300,
    )
    assert code == 0, err
    summary = json.loads((d / "out" / "summary.json").read_text())
    trace = json.loads((d / "out" / "trace.json").read_text())
    return im, summary, trace, d / "out"


@pytest.fixture(scope="module")
def sc_py():
    return porelab.permeability(sc_array(), voxel_size=VOXEL, axis="z", periodic=True)


def test_sc_array_equals_the_command_line_to_the_last_bit(sc_cli, sc_py):
    _, summary, _, _ = sc_cli
    assert sc_py.permeability_m2 == summary["permeability_m2"]
    assert sc_py.hydraulic_tortuosity == summary["hydraulic_tortuosity"]
    assert sc_py.porosity == summary["porosity"]
    assert sc_py.iterations == summary["iterations"]
    assert sc_py.converged and summary["converged"]


def test_index_order_is_z_y_x():
    # Solid layers normal to z (im[z, y, x] with z % 4 == 0): slits open along
    # x and y, closed along z.
    im = np.zeros((16, 12, 12), bool)
    im[::4] = True
    kx, ky, kz = (porelab.permeability(im, VOXEL, axis=a, periodic=True) for a in "xyz")
    assert kx.permeability_m2 > 0 and np.isclose(kx.permeability_m2, ky.permeability_m2, rtol=1e-12)
    assert kz.permeability_m2 == 0.0 and kz.impermeable_reason
    # Plane Poiseuille in slits of N = 3 voxels, a quarter of the box solid:
    # the MAC scheme's exact discrete value is (N h)²/12 · (1 + 2/N²) on the
    # open fraction (stokes.rs, plane_slit_permeability_is_h2_over_12); only
    # the solver's 1e-5 criterion is left.
    k_mac = (3 * VOXEL) ** 2 / 12 * 0.75 * (1 + 2 / 9)
    assert abs(kx.permeability_m2 / k_mac - 1) < 1e-5


def test_to_dict_has_the_keys_of_summary_json(sc_cli, sc_py):
    _, summary, _, _ = sc_cli
    d = sc_py.to_dict()
    assert set(d) == set(summary) - {"streamlines"}  # the CLI ran with --streamlines
    assert d["permeability_m2"] == sc_py.permeability_m2
    assert d["input"]["kind"] == "array"


def test_streamlines_equal_the_command_line(sc_cli, sc_py):
    _, _, trace, _ = sc_cli
    s = porelab.streamlines(sc_py, n=300)
    d = s.to_dict()
    assert set(d) == set(trace) and set(d["trace"]) == set(trace["trace"])
    d, trace = d["trace"], trace["trace"]
    assert d["tortuosity"] == trace["tortuosity"]
    assert d["fates"] == trace["fates"] and len(s) == trace["streamlines"]
    assert s.lengths.shape == s.tortuosities.shape == (len(s),)
    assert s.seeds.shape == (len(s), 3) and s.projected_tortuosities.shape == (len(s), 2)
    reached = np.array(s.fates) == "outlet"
    assert np.isclose(s.tortuosities[reached].mean(), trace["tortuosity"]["mean"], rtol=1e-12)
    line = s.polylines[0]
    assert line.ndim == 2 and line.shape[1] == 3 and np.allclose(line[0], s.seeds[0])
    assert set(s.fates) <= {"outlet", "stalled", "wall", "too_long", "recirculating", "too_many_steps"}


def test_streamlines_of_a_flow_folder_are_the_command_lines_trace(sc_cli, tmp_path):
    """The folder the command line's flow wrote, traced from Python: its
    trace.json; a folder without a finished flow, or with an unconverged
    one, is refused."""
    import shutil
    _, _, trace, folder = sc_cli
    s = porelab.streamlines(folder, n=300)

    def statistics(t):  # without its clock
        return {k: v for k, v in t["trace"].items() if k != "wall_time_s"}

    assert statistics(s.to_dict()) == statistics(trace)
    assert len(s) == trace["trace"]["streamlines"]
    with pytest.raises(ValueError, match="not the folder of a finished porelab flow"):
        porelab.streamlines(tmp_path, n=300)
    bad = tmp_path / "unconverged"
    shutil.copytree(folder, bad)
    summary = json.loads((bad / "summary.json").read_text())
    summary["converged"] = False
    (bad / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match="did not converge"):
        porelab.streamlines(bad, n=300)
    summary.update(converged=True, impermeable=True, impermeable_reason="no pore path")
    (bad / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=r"impermeable \(no pore path\)"):
        porelab.streamlines(bad, n=300)
    with pytest.raises(TypeError, match="the folder of a porelab flow"):
        porelab.streamlines(42, n=300)


def test_velocity_and_pressure_arrays(sc_py):
    im = sc_array()
    v, p = sc_py.velocity, sc_py.pressure
    assert v.shape == im.shape + (3,) and p.shape == im.shape
    assert v.dtype == np.float64 and p.dtype == np.float64
    assert not np.any(v[im & np.roll(im, 1, 0) & np.roll(im, -1, 0)
                        & np.roll(im, 1, 1) & np.roll(im, -1, 1)
                        & np.roll(im, 1, 2) & np.roll(im, -1, 2)])
    # The mean axial velocity over the box is the Darcy velocity (faces
    # averaged to centres keep the mean in a periodic cell).
    assert np.isclose(v[..., 2].mean(), sc_py.darcy_velocity_m_s, rtol=1e-12)
    assert sc_py.velocity is sc_py.velocity  # built once


DTYPES = [
    lambda im: im,
    lambda im: np.asfortranarray(im),
    lambda im: np.repeat(im, 2, axis=2)[:, :, ::2],
    lambda im: np.ascontiguousarray(im.transpose(2, 1, 0)).transpose(2, 1, 0),
    lambda im: im.astype(np.uint8),
    lambda im: im.astype(np.uint8) * 255,
    lambda im: im.astype(np.int64),
    lambda im: im.astype(np.uint16) * 7,
    lambda im: im.astype(np.float32),
    lambda im: im.astype(np.float64),
]


@pytest.mark.parametrize("make", DTYPES, ids=["bool", "fortran", "strided", "transposed",
                                               "uint8", "uint8x255", "int64", "uint16", "float32",
                                               "float64"])
def test_every_dtype_and_memory_order_gives_the_same_answer(make, sc_py):
    r = porelab.permeability(make(sc_array()), voxel_size=VOXEL, periodic=True)
    assert r.permeability_m2 == sc_py.permeability_m2


def test_partial_volume_grey_levels_agree_across_dtypes():
    im = sc_array(16)
    grey = np.where(im, 1.0, 0.0)
    grey[8, 8, 3] = 0.5
    k = [porelab.permeability(a, VOXEL, periodic=True, walls="partial_volume").permeability_m2
         for a in (grey, grey.astype(np.float32))]
    assert k[0] == k[1]
    b = [porelab.permeability(a, VOXEL, periodic=True, walls="partial_volume").permeability_m2
         for a in (im, im.astype(np.uint8) * 255, im.astype(np.float64))]
    assert b[0] == b[1] == b[2]


@pytest.mark.parametrize("image, kind, words", [
    (np.zeros((4, 4), bool), ValueError, "3D array"),
    (np.zeros((0, 4, 4), bool), ValueError, "empty"),
    (np.full((4, 4, 4), np.nan), ValueError, "image[0, 0, 0] = NaN"),
    (np.full((4, 4, 4), 0.5), ValueError, "partial_volume"),
    (np.zeros((4, 4, 4), complex), TypeError, "complex"),
    ([[[0, 1]]], TypeError, "NumPy array"),
])
def test_bad_arrays_raise_a_clear_error(image, kind, words):
    with pytest.raises(kind, match=None) as e:
        porelab.permeability(image, VOXEL, periodic=True)
    assert words in str(e.value), str(e.value)


def test_a_nan_inside_is_located():
    im = np.zeros((5, 6, 7), np.float64)
    im[3, 2, 1] = np.nan
    with pytest.raises(ValueError, match=r"image\[3, 2, 1\]"):
        porelab.permeability(im, VOXEL, walls="partial_volume")


@pytest.mark.parametrize("kwargs, words", [
    (dict(voxel_size=-1.0), "voxel_size"),
    (dict(voxel_size=VOXEL, axis="w"), "axis"),
    (dict(voxel_size=VOXEL, walls="smooth"), "walls"),
    (dict(voxel_size=VOXEL, solver="lbm"), "solver"),
    (dict(voxel_size=VOXEL, threads=-2), "threads"),
    (dict(voxel_size=VOXEL, on_not_converged="shout"), "on_not_converged"),
    (dict(voxel_size=VOXEL, viscosity_pa_s=0.0), "viscosity"),
    (dict(voxel_size=VOXEL, krylov_storage="f16"), "krylov_storage"),
    (dict(voxel_size=VOXEL, krylov_storage="f32", tolerance=1e-7), "at least 1e-6 with f32"),
])
def test_bad_arguments_raise_value_errors(kwargs, words):
    with pytest.raises(ValueError) as e:
        porelab.permeability(sc_array(8), **kwargs)
    assert words in str(e.value), str(e.value)


def test_default_storage_is_f32_and_agrees_with_f64_within_the_criterion(sc_py):
    # The default, "auto", is f32 at the default tolerance (1e-5) and f64 below 1e-6.
    r = porelab.permeability(sc_array(), VOXEL, periodic=True, krylov_storage="f64")
    assert sc_py.to_dict()["krylov_storage"] == "f32" and r.to_dict()["krylov_storage"] == "f64"
    assert abs(r.permeability_m2 / sc_py.permeability_m2 - 1) < 1e-5
    assert abs(r.iterations - sc_py.iterations) <= 2
    f32 = porelab.permeability(sc_array(), VOXEL, periodic=True, krylov_storage="f32")
    assert f32.permeability_m2 == sc_py.permeability_m2
    tight = porelab.permeability(sc_array(), VOXEL, periodic=True, tolerance=1e-7)
    assert tight.to_dict()["krylov_storage"] == "f64"


def test_a_grid_too_large_for_memory_is_refused_before_it_is_read():
    # A broadcast view: 4096³ voxels that occupy one byte.
    huge = np.broadcast_to(np.zeros(1, bool), (4096, 4096, 4096))
    with pytest.raises(MemoryError, match="memory"):
        porelab.permeability(huge, VOXEL, periodic=True)


def test_an_all_solid_image_is_impermeable_not_an_error():
    r = porelab.permeability(np.ones((8, 8, 8), bool), VOXEL)
    assert r.permeability_m2 == 0.0 and r.impermeable_reason
    with pytest.raises(ValueError, match="impermeable"):
        porelab.streamlines(r, n=10)


def test_an_unconverged_solve_warns_or_raises():
    im = sc_array(16)
    with pytest.warns(porelab.NotConverged, match="steady criterion"):
        r = porelab.permeability(im, VOXEL, periodic=True, max_iterations=3)
    assert not r.converged and r.iterations == 3
    with pytest.raises(porelab.NotConverged):
        porelab.permeability(im, VOXEL, periodic=True, max_iterations=3, on_not_converged="raise")
    with pytest.raises(ValueError, match="did not converge"):
        porelab.streamlines(r, n=10)


def test_progress_sees_the_iterations_and_its_exception_stops_the_solve():
    events = []
    r = porelab.permeability(sc_array(16), VOXEL, periodic=True, progress=events.append)
    assert events and all(e["stage"] == "flow" for e in events)
    assert events[-1]["iteration"] == r.iterations

    def fail(event):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        porelab.permeability(sc_array(16), VOXEL, periodic=True, progress=fail)


def test_the_solve_releases_the_gil():
    im = sc_array(48)
    done = threading.Event()
    ticks = 0

    def solve():
        porelab.permeability(im, VOXEL, periodic=True, tolerance=1e-9, threads=1)
        done.set()

    t = threading.Thread(target=solve)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - start
    # With the GIL held the main thread could not run at all during the solve.
    assert elapsed > 0.05 and ticks > 0.3 * elapsed / 0.0012, (ticks, elapsed)


def interrupted(tmp_path, call, after_s):
    """Runs ``call`` (Python source) in a subprocess and sends it SIGINT after
    ``after_s`` seconds: it must raise KeyboardInterrupt within 5 s."""
    script = tmp_path / "interrupted.py"
    script.write_text(textwrap.dedent(f"""
        import numpy as np, porelab, signal, sys
        # Ctrl-C as in a terminal, even where this test runs in the
        # background (a non-interactive shell starts background jobs with
        # SIGINT ignored, and Python then installs no handler).
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("start", flush=True)
        try:
            {call}
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(7)
        print("finished", flush=True)
    """))
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(after_s)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 7 and "interrupted" in out, out
    assert time.perf_counter() - sent < 5.0


def test_ctrl_c_stops_a_long_solve(tmp_path):
    # 128³ at a tolerance it cannot reach: far longer than the 1.5 s before
    # the signal, so the signal always lands in the solve.
    interrupted(tmp_path, "porelab.permeability(np.random.default_rng(1).random((128, 128, 128)) < 0.3, "
                "1e-5, periodic=True, tolerance=1e-14, max_iterations=100000)", 1.5)


def test_ddl_equals_the_command_line(tmp_path):
    rows = porelab.ddl(salt_molar=1e-3, valence=1, surface_charge=0.121, specific_surface=800,
                       pressures_kpa=[10, 100, 1000])
    code, _, err = cli("clay", "ddl", "--salt-molar", 1e-3, "--surface-charge-c-m2", 0.121,
                       "--pressures-kpa", "10,100,1000", "--json", tmp_path / "d.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "d.json").read_text())
    assert rows == doc["points"]
    full = porelab.ddl(1e-3, surface_charge=0.121, pressures_kpa=[10, 100, 1000], full=True)
    assert full == doc
    with pytest.raises(ValueError, match="exactly one"):
        porelab.ddl(1e-3)
    with pytest.raises(ValueError, match="pressures"):
        porelab.ddl(1e-3, surface_charge=0.121, pressures_kpa=[-1])


TINY_PACK = {
    "seed": 1,
    "mould": {"diameter_mm": 5.0},
    "sample": {"height_mm": 2.5},
    "psd": {"diameters_mm": [0.8, 0.9, 1.0], "percent_passing": [0.0, 50.0, 100.0]},
    "particles": {"youngs_modulus_pa": 5e7, "poisson_ratio": 0.22, "density_kg_m3": 2500.0,
                  "friction": 0.3, "rolling_friction": 0.0, "restitution": 0.8},
    "wall": {"youngs_modulus_pa": 5e7, "poisson_ratio": 0.3, "density_kg_m3": 7800.0,
             "friction": 0.2, "restitution": 0.8},
    "contact": {"model": "hertz_mindlin"},
    "vibration": {"duration_s": 0.05, "settle_after_s": 0.02},
}


@pytest.fixture(scope="module")
def tiny_pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("pack")
    events = []
    r = porelab.pack(TINY_PACK, out=out, progress=events.append)
    return r, out, events


def test_pack_from_a_dict_matches_its_files(tiny_pack):
    r, out, events = tiny_pack
    summary = json.loads((out / "summary.json").read_text())
    assert r.to_dict() == summary
    assert r.loose.void_ratio == summary["void_ratio_loose"]
    assert r.dense.void_ratio == summary["void_ratio_dense"]
    n = summary["n_particles"]
    assert r.loose.positions.shape == (n, 3) and r.loose.radii.shape == (n,)
    rows = np.loadtxt(out / "packing_dense.csv", delimiter=",", skiprows=1)
    assert np.allclose(rows[:, :3], r.dense.positions, rtol=1e-12, atol=0)
    assert {e["stage"] for e in events} == {"deposition", "vibration"}


def test_a_resume_needs_its_folder_and_its_checkpoint(tiny_pack, tmp_path):
    with pytest.raises(ValueError, match="out="):
        porelab.pack(TINY_PACK, resume=True)
    # A finished run leaves no checkpoint: nothing to continue.
    _, out, _ = tiny_pack
    assert not (out / "pack_checkpoint.bin").exists()
    with pytest.raises(Exception) as e:
        porelab.pack(TINY_PACK, out=tmp_path, resume=True)
    assert "pack_checkpoint.bin" in str(e.value) and "without --resume" in str(e.value)


def test_ctrl_c_while_the_table_runs_leaves_a_checkpoint_to_resume(tmp_path):
    """Ctrl-C during the vibration writes pack_checkpoint.bin at the next
    height record; resume=True then gives the uninterrupted run's packing,
    byte for byte (a vibration of 0.3 s: the stop lands while the table runs)."""
    cfg = {**TINY_PACK, "vibration": {"duration_s": 0.3, "settle_after_s": 0.02}}
    whole = porelab.pack(cfg, out=tmp_path / "whole")
    sent = []

    def interrupt_once(event):
        if event["stage"] == "vibration" and event["done"] >= 20 and not sent:
            sent.append(event["done"])
            os.kill(os.getpid(), signal.SIGINT)

    cut = tmp_path / "cut"
    # Ctrl-C as in a terminal, even where the suite runs in the background
    # (SIGINT ignored there, and Python then installs no handler).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            porelab.pack(cfg, out=cut, progress=interrupt_once)
    finally:
        signal.signal(signal.SIGINT, previous)
    head = json.loads((cut / "pack_checkpoint.bin").read_bytes().split(b"\n", 1)[0])
    state = head["stage"]["state"]
    assert head["stage"]["stage"] == "vibration" and state is not None
    # The preload done, the table not yet stopped.
    assert state["preload"] is not None and "after_table" not in state
    resumed = porelab.pack(cfg, out=cut, resume=True)
    assert resumed.dense.void_ratio == whole.dense.void_ratio
    for f in ["packing_dense.csv", "vibration.csv"]:
        assert (cut / f).read_bytes() == (tmp_path / "whole" / f).read_bytes(), f
    assert not (cut / "pack_checkpoint.bin").exists()


def test_pack_from_toml_is_the_pack_from_the_dict(tiny_pack, tmp_path):
    r, _, _ = tiny_pack
    lines = []
    for key, value in TINY_PACK.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {json.dumps(value)}")
    for key, value in TINY_PACK.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in value.items()]
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("\n".join(lines) + "\n")
    again = porelab.pack(cfg, loose_only=True)
    assert again.dense is None
    assert np.array_equal(again.loose.positions, r.loose.positions)


def test_pack_refuses_unknown_keys_with_the_file_message(tmp_path):
    bad = dict(TINY_PACK, mould={"diameter_mm": 5.0, "colour": "blue"})
    with pytest.raises(ValueError, match="colour"):
        porelab.pack(bad)
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[mould]\ndiameter_mm = -5.0\n")
    with pytest.raises(ValueError, match="bad.toml"):
        porelab.pack(cfg)
    with pytest.raises(OSError):
        porelab.pack(tmp_path / "missing.toml")


def test_run_refuses_a_resume_without_a_run(tmp_path):
    with pytest.raises(ValueError, match="no run to resume"):
        porelab.run(out=tmp_path / "empty", resume=True)


#: How the command line's tests shrink an example (crates/porelab-cli/tests/
#: common/mod.rs): 7 mm mould, 4 mm of 0.8–1.0 mm beads, the softer beads.
TINY_SHRINK = [
    ("diameter_mm = 12.0", "diameter_mm = 7.0"),
    ("height_mm = 8.0", "height_mm = 4.0"),
    ("[0.8, 1.0, 1.25, 1.6]", "[0.8, 0.9, 1.0]"),
    ("[0.0, 30.0, 70.0, 100.0]", "[0.0, 50.0, 100.0]"),
    ("duration_s = 0.5", "duration_s = 0.1"),
    ("youngs_modulus_pa = 1e9", "youngs_modulus_pa = 5e7"),
]


def tiny_example(name, more=()):
    """examples/NAME shrunk by TINY_SHRINK and then by ``more``."""
    text = (REPO / "examples" / name).read_text()
    for a, b in [*TINY_SHRINK, *more]:
        assert a in text, a
        text = text.replace(a, b)
    return text


def tiny_run_toml():
    """examples/run_default.toml shrunk as the command line's run test does it
    (crates/porelab-cli/tests/run_cli.rs)."""
    return tiny_example("run_default.toml", [
        ("cells_per_diameter = 8.0", "cells_per_diameter = 5.0"),
        ("seeds = 30000", "seeds = 400"),
    ])


def tiny_rev_toml(mould_ratios="[3.0, 4.0]"):
    """The tiny quick example with a [rev] section of a few moulds and cubes."""
    return tiny_example("quick.toml") + (
        f"\n[rev]\nslice_thicknesses_mm = [1.0]\nmould_ratios = {mould_ratios}\n"
        "cube_edges_d50 = [1.5, 2.0]\ncells_per_diameter = 5.0\n")


def test_rev_writes_what_the_command_line_writes_and_resumes(tmp_path):
    cfg = tmp_path / "rev.toml"
    cfg.write_text(tiny_rev_toml())
    code, _, err = cli("rev", cfg, "--out", tmp_path / "cli", "--quiet")
    assert code == 0, err
    events = []
    s = porelab.rev(cfg, out=tmp_path / "py", progress=events.append)
    assert s == json.loads((tmp_path / "py" / "rev.json").read_text())
    # Every line the command line prints: the reference sample, each mould and cube.
    lines = [e["line"] for e in events if "line" in e]
    assert lines[0].startswith("porelab rev: the reference sample"), lines
    assert [l.split(":")[0].split(" (")[0] for l in lines[1:]] == [
        "e_max", "e_max", "cube 1.5 d50", "cube 2 d50"], lines
    assert {e["stage"] for e in events if "line" in e} == {"rev"}
    for f in ["slices.csv", "emax.csv", "cubes.csv"]:
        assert (tmp_path / "cli" / f).read_bytes() == (tmp_path / "py" / f).read_bytes(), f
    assert [len(s[k]["points"]) for k in ("e_max", "cubes")] == [2, 2]
    # One more mould: the two finished ones are kept as they were.
    cfg.write_text(tiny_rev_toml("[3.0, 4.0, 5.0]"))
    more = porelab.rev(cfg, out=tmp_path / "py", only=["emax"], resume=True)
    assert more["e_max"]["points"][:2] == s["e_max"]["points"]
    assert len(more["e_max"]["points"]) == 3 and "cubes" not in more
    with pytest.raises(ValueError, match="not a part of the study"):
        porelab.rev(cfg, out=tmp_path / "x", only=["bogus"])
    with pytest.raises(ValueError, match="no study to resume"):
        porelab.rev(cfg, out=tmp_path / "empty", resume=True)


#: The command line's small clay experiment (crates/porelab-cli/tests/clay_cli.rs).
SMALL_CLAY = (REPO / "crates" / "porelab-cli" / "tests" / "small_clay.toml").read_text()


def test_consolidate_writes_what_the_command_line_writes_and_resumes(tmp_path):
    cfg = tmp_path / "clay.toml"
    cfg.write_text(SMALL_CLAY)
    code, _, err = cli("clay", "consolidate", cfg, "--out", tmp_path / "cli", "--quiet")
    assert code == 0, err
    events = []
    s = porelab.consolidate(cfg, out=tmp_path / "py", progress=events.append)
    assert s == json.loads((tmp_path / "py" / "summary.json").read_text())
    # A line per finished load step, as the command line prints it, and the
    # relaxation's progress between them.
    lines = [e["line"] for e in events if "line" in e]
    assert [l.split(" kPa")[0].split()[-1] for l in lines] == ["50.0", "500.0", "100.0"], lines
    assert all(e["stage"] == "consolidation" for e in events)
    assert any("relaxation step" in e.get("message", "") for e in events)
    last = [e for e in events if "done" in e][-1]
    assert (last["done"], last["total"], last["unit"]) == (3, 3, "load steps")

    def steps(d):  # steps.csv without its wall-time columns
        return [l.rsplit(",", 2)[0] for l in (d / "steps.csv").read_text().splitlines()]

    def records(summary):
        return [{k: v for k, v in r.items() if k not in ("relaxation_s", "flow_s")}
                for r in summary["records"]]

    assert steps(tmp_path / "cli") == steps(tmp_path / "py")
    assert len(s["records"]) == 3 and s["complete"]
    # The loading branch alone, then resumed with its unloading step added.
    part = tmp_path / "part.toml"
    part.write_text(SMALL_CLAY.replace("unloading_kpa = [100]\n", ""))
    first = porelab.consolidate(part, out=tmp_path / "part")
    assert len(first["records"]) == 2
    more = porelab.consolidate(cfg, out=tmp_path / "part", resume=True)
    assert records(more) == records(s) and more["complete"]
    with pytest.raises(ValueError, match="run without --resume"):
        porelab.consolidate(cfg, out=tmp_path / "empty", resume=True)
    # The same experiment as a dict; an unknown key named as in a file.
    import tomllib
    as_dict = tomllib.loads(SMALL_CLAY)
    d = porelab.consolidate(as_dict, out=tmp_path / "dict")
    assert records(d) == records(s)
    as_dict["fluid"]["salt_molarity"] = 1.0
    with pytest.raises(ValueError, match="the configuration dict.*unknown field `salt_molarity`"):
        porelab.consolidate(as_dict, out=tmp_path / "bad")


def test_an_exception_in_progress_stops_a_consolidation_that_then_resumes(tmp_path):
    """The callback raises at the first finished load step: the test stops
    with that exception, keeps its checkpoint, and resume=True ends with the
    uninterrupted test's records."""
    cfg = tmp_path / "clay.toml"
    # 40 platelets and six steps, about 2 s: the stop lands long before the end.
    longer = SMALL_CLAY.replace("platelets = 16", "platelets = 40").replace(
        "loading_kpa = [50, 500]", "loading_kpa = [50, 200, 500, 1000]").replace(
        "unloading_kpa = [100]", "unloading_kpa = [500, 100]")
    assert "platelets = 40" in longer and "1000]" in longer and "[500, 100]" in longer
    cfg.write_text(longer)
    whole = porelab.consolidate(cfg, out=tmp_path / "whole")

    class Enough(Exception):
        pass

    def stop_after_a_step(event):
        if "line" in event:
            raise Enough(event["line"])

    with pytest.raises(Enough, match="50.0 kPa"):
        porelab.consolidate(cfg, out=tmp_path / "cut", progress=stop_after_a_step)
    assert (tmp_path / "cut" / "consolidate_checkpoint.bin").exists()
    assert not (tmp_path / "cut" / "summary.json").exists()
    resumed = porelab.consolidate(cfg, out=tmp_path / "cut", resume=True)

    def records(summary):
        return [{k: v for k, v in r.items() if k not in ("relaxation_s", "flow_s")}
                for r in summary["records"]]

    assert records(resumed) == records(whole)


def test_couple_writes_what_the_command_line_writes_and_resumes(tmp_path):
    """The built-in ten Cate E2 sphere for 0.2 s: the command line's
    particles.csv byte for byte, from the built-in file and from a dict;
    the progress counts the simulated ms; a resume extends the run."""
    code, _, err = cli("couple", "--duration-s", "0.2", "--out", tmp_path / "cli", "--quiet")
    assert code == 0, err
    events = []
    s = porelab.couple(out=tmp_path / "py", duration_s=0.2, progress=events.append)
    assert s == json.loads((tmp_path / "py" / "summary.json").read_text())
    csv = (tmp_path / "cli" / "particles.csv").read_bytes()
    assert (tmp_path / "py" / "particles.csv").read_bytes() == csv
    assert abs(s["simulated_time_s"] - 0.2) < 1e-9
    last = [e for e in events if "done" in e][-1]
    assert (last["stage"], last["done"], last["total"], last["unit"]) == ("couple", 200, 200, "ms")
    more = porelab.couple(out=tmp_path / "py", duration_s=0.3, resume=True)
    assert abs(more["simulated_time_s"] - 0.3) < 1e-9
    import tomllib
    as_dict = tomllib.loads((REPO / "examples" / "settling_sphere.toml").read_text())
    porelab.couple(as_dict, out=tmp_path / "dict", duration_s=0.2)
    assert (tmp_path / "dict" / "particles.csv").read_bytes() == csv
    as_dict["fluid"]["viscosity"] = 0.2
    with pytest.raises(ValueError, match="the configuration dict.*unknown field `viscosity`"):
        porelab.couple(as_dict, out=tmp_path / "bad")
    with pytest.raises(ValueError, match="run without --resume"):
        porelab.couple(out=tmp_path / "empty", resume=True)
    with pytest.raises(ValueError, match="--duration-s"):
        porelab.couple(out=tmp_path / "bad", duration_s=-1.0)


def test_run_writes_what_the_command_line_writes(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(tiny_run_toml())
    code, _, err = cli("run", cfg, "--out", tmp_path / "cli", "--quiet")
    assert code == 0, err
    events = []
    report = porelab.run(cfg, out=tmp_path / "py", progress=events.append)
    assert report == json.loads((tmp_path / "py" / "report.json").read_text())
    # A line as each stage begins and ends; the stages' own updates between.
    lines = [e["line"] for e in events if e["stage"] == "run"]
    begun = [l.split("] ")[1] for l in lines[0::2]]
    assert begun[:3] == ["pack", "flow_loose", "flow_dense"], lines
    assert [l.split(" done in")[0] for l in lines[1::2]] == begun, lines
    assert {e["stage"] for e in events} - {"run"} <= {"deposition", "vibration", "flow", "streamlines"}
    same = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "compare_outputs.py"), tmp_path / "cli",
         tmp_path / "py", "--ignore-key", "path"],
        capture_output=True, text=True)
    assert same.returncode == 0, same.stdout + same.stderr


def test_ctrl_c_stops_a_pack(tmp_path):
    interrupted(tmp_path, "porelab.pack()  # the built-in quick example: minutes", 3.0)


def test_packing_permeability_equals_the_command_line_on_the_packs_file(tiny_pack, tmp_path):
    r, out, _ = tiny_pack
    k = porelab.packing_permeability(r.dense, cells_per_diameter=6)
    code, _, err = cli("flow", "--packing", out / "packing_dense.csv", "--cells-per-diameter", 6,
                       "--out", tmp_path / "flow", "--quiet")
    assert code == 0, err
    summary = json.loads((tmp_path / "flow" / "summary.json").read_text())
    # The CSV holds every digit (shortest round trip), and the mould diameter
    # comes from the pack either way.
    assert k.permeability_m2 == summary["permeability_m2"]
    assert k.iterations == summary["iterations"]
    d = k.to_dict()
    assert d["input"]["mould_diameter_m"] == summary["input"]["mould_diameter_m"]
    assert k.velocity.shape == tuple(reversed(summary["grid"]["dims"])) + (3,)
    # The same spheres as plain arrays, with the mould diameter given.
    again = porelab.packing_permeability((r.dense.positions, r.dense.radii), cells_per_diameter=6,
                                         mould_diameter_m=r.dense.mould_diameter_m)
    assert again.permeability_m2 == k.permeability_m2


def test_packing_permeability_refuses_bad_spheres():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        porelab.packing_permeability((np.zeros((4, 2)), np.ones(4)))
    with pytest.raises(ValueError, match="one radius per centre"):
        porelab.packing_permeability((np.zeros((4, 3)), np.ones(3)))
    with pytest.raises(ValueError, match="radius"):
        porelab.packing_permeability((np.zeros((1, 3)), np.array([-1.0])))
    with pytest.raises(TypeError, match="PackState"):
        porelab.packing_permeability(np.zeros((4, 3)))


def test_the_type_stubs_match_the_extension():
    """_porelab.pyi names every function of the extension with its parameters
    in order (editors and type checkers read the stubs, not the extension)."""
    import ast
    import inspect
    stubs = ast.parse((Path(porelab.__file__).parent / "_porelab.pyi").read_text())
    stubbed = {f.name: [a.arg for a in f.args.args]
               for f in stubs.body if isinstance(f, ast.FunctionDef)}
    native = {n: list(inspect.signature(f).parameters)
              for n, f in vars(porelab._porelab).items()
              if callable(f) and not isinstance(f, type) and not n.startswith("_")}
    assert stubbed == native
