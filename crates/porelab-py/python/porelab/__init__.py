"""porelab — a virtual soil laboratory, from Python.

Pore-scale permeability of images and sphere packings (a staggered-grid Stokes
solver, verified against Zick & Homsy and van der Hoef et al.), streamlines and
their tortuosity, DEM packings prepared the way a laboratory does (deposition,
then vibration after ASTM D4253), the clay double layer and oedometer, and the
whole SIMSOLS experiment. The same code as the ``porelab`` command line: the same numbers,
files and messages.

Conventions (every function says which it uses):

* Images are NumPy arrays indexed ``[z, y, x]`` (C order, x fastest), as in
  PoreSpy. **True / nonzero = solid** — the opposite of PoreSpy, whose True is
  pore space: pass ``~im`` for a PoreSpy image.
* Vectors (velocities, positions, streamline points) have columns
  ``(x, y, z)``; a velocity array is ``velocity[z, y, x, component]``.
* Units are SI and are in the names: ``voxel_size`` in m, ``permeability_m2``,
  ``pressure_drop_pa``; the clay functions take kPa, mol/L and m²/g, as named.

Long calls release the GIL, stop with Ctrl-C (``KeyboardInterrupt``) and take
an optional ``progress`` callable that receives a dict per update (see
:func:`tqdm_progress`): ``stage`` always; a solve's ``iteration`` and
``residual``; a counted stage's ``done``, ``total`` and ``unit``; the
command line's progress ``message``; or a ``line`` the command line prints
(a finished load step, a stage begun), every one of which is delivered,
where of the updates the newest is. Errors are ``ValueError`` (bad input, with the
command line's message), ``TypeError`` (an array of a dtype that has no
meaning here), ``MemoryError`` (a job that would not fit this machine, refused
before it starts), ``OSError`` and ``ArithmeticError`` (a solver that failed
numerically). A solve that ends before its steady criterion warns with
:class:`NotConverged` (or raises it, with ``on_not_converged="raise"``).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _porelab
from ._porelab import FlowResult, PackResult, PackState, StreamlineResult

__version__ = _porelab.__version__

__all__ = [
    "FlowResult",
    "NotConverged",
    "PackResult",
    "PackState",
    "StreamlineResult",
    "consolidate",
    "couple",
    "ddl",
    "pack",
    "packing_permeability",
    "permeability",
    "rev",
    "run",
    "streamlines",
    "tqdm_progress",
]

#: The experiments' defaults, from the library (one place for each value).
_D = _porelab.DEFAULTS

#: Water at 20 °C (IAPWS): density (kg/m³) and dynamic viscosity (Pa s).
WATER_20C = {"density_kg_m3": _D["density_kg_m3"], "viscosity_pa_s": _D["viscosity_pa_s"]}

_AXES = {"x": 0, "y": 1, "z": 2, 0: 0, 1: 1, 2: 2}

Progress = Optional[Callable[[dict], Any]]


class NotConverged(RuntimeWarning):
    """A solve or a sample preparation ended before its steady criterion.

    Issued as a warning (the result is returned, with ``converged = False``)
    or raised, with ``on_not_converged="raise"``."""


def _verdict(message: Optional[str], on_not_converged: str) -> None:
    if message is None:
        return
    if on_not_converged == "raise":
        raise NotConverged(message)
    if on_not_converged == "warn":
        warnings.warn(message, NotConverged, stacklevel=3)


def _check_policy(on_not_converged: str) -> None:
    if on_not_converged not in ("warn", "raise", "ignore"):
        raise ValueError(
            f"on_not_converged = {on_not_converged!r}: must be 'warn', 'raise' or 'ignore'"
        )


def _flow_args(axis, *, voxel_size=None, cells_per_diameter=None, box_m=None,
               mould_diameter_m=None, periodic=False, walls="staircase", pressure_drop_pa,
               body_force_n_m3, viscosity_pa_s, density_kg_m3, solver, tolerance,
               max_iterations, reservoir_cells, krylov_storage) -> dict:
    """The argument dict of the native flow calls, numbers as floats."""
    if axis not in _AXES:
        raise ValueError(f"axis = {axis!r}: must be 'x', 'y' or 'z' (or 0, 1, 2)")

    def opt(x):
        return None if x is None else float(x)

    return dict(
        voxel_size=opt(voxel_size),
        cells_per_diameter=opt(cells_per_diameter),
        box_m=None if box_m is None else [float(b) for b in box_m],
        mould_diameter_m=opt(mould_diameter_m),
        axis=_AXES[axis],
        periodic=bool(periodic),
        walls=walls,
        pressure_drop_pa=float(pressure_drop_pa),
        body_force_n_m3=opt(body_force_n_m3),
        viscosity_pa_s=float(viscosity_pa_s),
        density_kg_m3=float(density_kg_m3),
        solver=solver,
        tolerance=tolerance,
        max_iterations=max_iterations,
        reservoir_cells=reservoir_cells,
        krylov_storage=krylov_storage,
    )


def _converged(r: FlowResult, on_not_converged: str) -> FlowResult:
    """`r`, after warning or raising NotConverged if its solve did not converge."""
    if not r.converged:
        _verdict(
            f"the solver did not reach the steady criterion in {r.iterations} iterations "
            f"(residual {r.residual:.2e}); the result has converged = False",
            on_not_converged,
        )
    return r


def _threads(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads = {threads!r}: must be an integer ≥ 0 (0 uses every core)")
    return int(threads)


def permeability(
    image: np.ndarray,
    voxel_size: float,
    axis: Union[str, int] = "z",
    periodic: bool = False,
    *,
    walls: str = "staircase",
    pressure_drop_pa: float = _D["pressure_drop_pa"],
    body_force_n_m3: Optional[float] = None,
    viscosity_pa_s: float = WATER_20C["viscosity_pa_s"],
    density_kg_m3: float = WATER_20C["density_kg_m3"],
    solver: str = "stokes",
    tolerance: Optional[float] = None,
    max_iterations: Optional[int] = None,
    reservoir_cells: Optional[int] = None,
    krylov_storage: str = "auto",
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> FlowResult:
    """Permeability, hydraulic conductivity and tortuosity of a segmented image.

    Parameters
    ----------
    image : ndarray, shape (nz, ny, nx)
        Indexed ``[z, y, x]``. bool or any integer dtype: True / nonzero =
        solid, 0 = pore (as the command line reads a raw image). With
        ``walls="partial_volume"`` the values are solid fractions: uint8 v/255,
        uint16 v/65535, float32/float64 in [0, 1]. Any memory order; a
        C-contiguous array is read in place.
    voxel_size : float
        Voxel edge (m).
    axis : "x", "y" or "z" (or 0, 1, 2)
        Flow direction.
    periodic : bool
        False: the permeameter — the image between two fluid reservoirs along
        the axis, its sides sealed (walls on the grid's seams; a one-voxel
        solid sleeve for the transient solver), driven by ``pressure_drop_pa``.
        True: the image is one period of a periodic medium, driven by
        ``body_force_n_m3`` (default ρ g, a hydraulic gradient of 1).
    walls : "staircase" or "partial_volume"
        Binary image with the walls on the voxel faces, or grey levels as
        solid fractions with the walls inside the voxels.
    pressure_drop_pa : float
        Pressure drop across the sample (Pa), permeameter.
    body_force_n_m3 : float, optional
        Body force (N/m³), periodic cell.
    viscosity_pa_s, density_kg_m3 : float
        The pore fluid (default water at 20 °C).
    solver : "stokes" or "navier_stokes"
        Steady Stokes (Re → 0, MINRES) or transient Navier–Stokes to steady state.
    tolerance, max_iterations : optional
        The steady criterion and the most iterations (the solver's defaults).
    reservoir_cells : int, optional
        Fluid cells of each reservoir (default 8).
    krylov_storage : "auto", "f64" or "f32"
        Precision of the Stokes solver's stored work vectors: "f32" needs 96
        bytes per cell less (about 1.35× the voxels fit) and solves faster,
        and k agrees with "f64" within the steady criterion; "auto" (the
        default) is "f32" where the tolerance is at least 1e-6, as the
        default is, and "f64" for a tighter one.
    threads : int
        Worker threads, 0 for every core; the result does not depend on it.
    progress : callable, optional
        Called with ``{"stage": "flow", "iteration", "residual",
        "darcy_velocity_m_s"}`` as the solve goes.
    on_not_converged : "warn", "raise" or "ignore"
        What an unconverged solve does (its result has ``converged = False``).

    Returns
    -------
    FlowResult
        ``permeability_m2`` (k, m²), ``hydraulic_conductivity_m_s`` (K = k ρ g / μ),
        ``porosity``, ``hydraulic_tortuosity``, ``converged``, ``velocity``
        (nz, ny, nx, 3; m/s, cell-centred), ``pressure`` (nz, ny, nx; Pa) and
        ``to_dict()`` with the keys of the command line's summary.json.
    """
    _check_policy(on_not_converged)
    if not isinstance(image, np.ndarray):
        raise TypeError(
            f"image: a {type(image).__name__}; give a NumPy array indexed [z, y, x] "
            "(np.asarray(...) converts lists and array-likes)"
        )
    args = _flow_args(
        axis, voxel_size=voxel_size, periodic=periodic, walls=walls,
        pressure_drop_pa=pressure_drop_pa, body_force_n_m3=body_force_n_m3,
        viscosity_pa_s=viscosity_pa_s, density_kg_m3=density_kg_m3, solver=solver,
        tolerance=tolerance, max_iterations=max_iterations, reservoir_cells=reservoir_cells,
        krylov_storage=krylov_storage,
    )
    r = _porelab.permeability(image, args, _threads(threads), progress)
    return _converged(r, on_not_converged)


def packing_permeability(
    sample: Union[PackState, tuple],
    *,
    cells_per_diameter: float = _D["cells_per_diameter"],
    voxel_size: Optional[float] = None,
    mould_diameter_m: Optional[float] = None,
    periodic_box_m: Optional[Sequence[float]] = None,
    axis: Union[str, int] = "z",
    pressure_drop_pa: float = _D["pressure_drop_pa"],
    body_force_n_m3: Optional[float] = None,
    viscosity_pa_s: float = WATER_20C["viscosity_pa_s"],
    density_kg_m3: float = WATER_20C["density_kg_m3"],
    solver: str = "stokes",
    tolerance: Optional[float] = None,
    max_iterations: Optional[int] = None,
    reservoir_cells: Optional[int] = None,
    krylov_storage: str = "auto",
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> FlowResult:
    """Permeability of a sphere packing: ``porelab flow --packing`` on arrays.

    Parameters
    ----------
    sample : PackState or (positions, radii)
        A state of :func:`pack` (its mould diameter comes with it), or sphere
        centres (N, 3) with columns (x, y, z) and radii (N,), in m; the mould
        axis is z.
    cells_per_diameter : float
        Cells per smallest sphere diameter (8 by default: ≈ +14 % on k of a
        dense packing, see docs/findings.md); ``voxel_size`` (m) overrides it.
    mould_diameter_m : float, optional
        Inner mould diameter (m). Default: the pack's, else the outermost
        sphere surface.
    periodic_box_m : (X, Y, Z), optional
        Solve one period of a periodic packing (box with its lower corner at
        the origin, m) instead of the permeameter; ``axis`` then picks the
        flow direction (a packing in its mould flows along z).
    Other parameters
        As for :func:`permeability`.

    Returns
    -------
    FlowResult
        As for :func:`permeability`; ``velocity`` and ``pressure`` cover the
        whole grid (mould and reservoirs), indexed [z, y, x].
    """
    _check_policy(on_not_converged)
    if isinstance(sample, PackState):
        positions, radii, pack_mould = sample.positions, sample.radii, sample.mould_diameter_m
    elif isinstance(sample, tuple) and len(sample) == 2:
        positions, radii, pack_mould = sample[0], sample[1], None
    else:
        raise TypeError(
            f"sample: a {type(sample).__name__}; give a PackState (pack(...).dense) or "
            "(positions (N, 3), radii (N,)) in m"
        )
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    if radii.ndim != 1:
        raise ValueError(f"radii: a 1D array of N radii is needed, not shape {radii.shape}")
    args = _flow_args(
        axis, voxel_size=voxel_size, cells_per_diameter=cells_per_diameter,
        box_m=periodic_box_m, mould_diameter_m=mould_diameter_m,
        periodic=periodic_box_m is not None, pressure_drop_pa=pressure_drop_pa,
        body_force_n_m3=body_force_n_m3, viscosity_pa_s=viscosity_pa_s,
        density_kg_m3=density_kg_m3, solver=solver, tolerance=tolerance,
        max_iterations=max_iterations, reservoir_cells=reservoir_cells,
        krylov_storage=krylov_storage,
    )
    r = _porelab.packing_permeability(positions, radii, pack_mould, args, _threads(threads), progress)
    return _converged(r, on_not_converged)


def streamlines(
    result: Union[FlowResult, str, os.PathLike],
    n: int = 30_000,
    *,
    seeding: str = "uniform",
    tolerance_cells: float = 1e-3,
    keep_points: bool = True,
    threads: int = 0,
    progress: Progress = None,
) -> StreamlineResult:
    """Streamlines through a solved flow, and their tortuosity.

    ``result`` is the :class:`FlowResult` of :func:`permeability` or
    :func:`packing_permeability`, or the folder of a finished ``porelab
    flow`` (its flow_field.bin and summary.json; ``porelab run`` leaves one
    per state, ``runs/default/dense``), traced as ``porelab trace`` does.
    ``n`` seeds on the inlet plane of the sample (``seeding="uniform"``, a
    square grid as in SIMSOLS, or ``"flux_weighted"``), traced by an adaptive
    Runge–Kutta scheme (local error ``tolerance_cells`` cells per step) to the
    outlet or until they stall. Seeds that fall in the solid are skipped.

    Returns a :class:`StreamlineResult`: ``lengths`` (m), ``tortuosities``
    (length / sample length), ``projected_tortuosities`` (n, 2),
    ``flux_shares``, ``travel_times_s``, ``fates``, ``seeds`` (n, 3),
    ``polylines`` (one (m, 3) array of (x, y, z) in m per streamline; empty
    with ``keep_points=False``) and ``to_dict()`` with the keys of the command
    line's trace.json (means, flux-weighted means, histograms).

    Raises ``ValueError`` for an unconverged or impermeable flow: paths through
    a field that is not the steady one would look like results.
    """
    if isinstance(result, (str, os.PathLike)):
        result = os.fspath(result)
    elif not isinstance(result, FlowResult):
        raise TypeError(
            f"result: a {type(result).__name__}; give the FlowResult of porelab.permeability, "
            "or the folder of a porelab flow"
        )
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n = {n!r}: must be a positive integer (seeds on the inlet plane)")
    return _porelab.streamlines(
        result, int(n), seeding, float(tolerance_cells), bool(keep_points), _threads(threads), progress
    )


def _config_args(config: Union[str, os.PathLike, Mapping[str, Any], None]):
    """An experiment as the extension takes it: (TOML file path, JSON of a dict)."""
    if isinstance(config, Mapping):
        return None, json.dumps(config)
    return (None if config is None else os.fspath(config)), None


def _on_config(native, config, on_not_converged: str, *args) -> dict:
    """A command that writes summary.json, on its experiment ``config`` (file,
    dict or None), with the verdict of a run short of its criterion."""
    _check_policy(on_not_converged)
    path, text = _config_args(config)
    summary, verdict = native(path, text, *args)
    _verdict(verdict, on_not_converged)
    return json.loads(summary)


def pack(
    config: Union[str, os.PathLike, Mapping[str, Any], None] = None,
    out: Union[str, os.PathLike, None] = None,
    *,
    loose_only: bool = False,
    vibration_s: Optional[float] = None,
    resume: bool = False,
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> PackResult:
    """Prepare a granular sample: deposition (e_max), then vibration (e_min).

    Parameters
    ----------
    config : path, dict or None
        A ``porelab pack`` TOML file, or a dict with the same sections and keys
        (units in the names, unknown keys rejected with the file's message);
        None runs the built-in ``examples/quick.toml``.
    out : path, optional
        Folder for the command line's files (summary.json, packings as CSV and
        VTK, profiles, plots). None: a temporary folder, removed afterwards.
    loose_only : bool
        Stop after the deposition.
    vibration_s : float, optional
        Override the vibration time (s).
    resume : bool
        Continue a run cut short from the checkpoint in ``out``
        (``pack_checkpoint.bin``: written at every settled layer, when the
        deposition ends, every 10 minutes of wall time, and where Ctrl-C
        stops the run), with the same experiment; the result is the
        uninterrupted run's, bit for bit.
    threads, progress
        As for :func:`permeability`; progress dicts carry ``stage``
        ("deposition" or "vibration"), ``done``, ``total``, ``unit`` and
        ``message``.
    on_not_converged : "warn", "raise" or "ignore"
        What a sample that did not come to rest within its time limits does.

    Returns
    -------
    PackResult
        ``loose`` and ``dense`` (:class:`PackState`: ``positions`` (N, 3) and
        ``radii`` (N,) in m, mould axis z with its base at z = 0;
        ``void_ratio``, ``porosity``, ``height_m``), ``to_dict()`` (the keys
        of summary.json) and ``not_at_rest``.
    """
    _check_policy(on_not_converged)
    path, text = _config_args(config)
    if out is None:
        if resume:
            raise ValueError("resume=True needs the folder of the run to continue: pass out=")
        with tempfile.TemporaryDirectory(prefix="porelab-pack-") as tmp:
            r = _porelab.pack(path, text, tmp, loose_only, vibration_s, _threads(threads), progress)
    else:
        r = _porelab.pack(
            path,
            text,
            os.fspath(out),
            loose_only,
            vibration_s,
            _threads(threads),
            progress,
            resume,
        )
    if r.not_at_rest is not None:
        _verdict(r.not_at_rest, on_not_converged)
    return r


def ddl(
    salt_molar: float,
    valence: int = 1,
    surface_charge: Optional[float] = None,
    specific_surface: float = _D["specific_surface_m2_g"],
    pressures_kpa: Sequence[float] = tuple(_D["ddl_pressures_kpa"]),
    *,
    surface_potential_mv: Optional[float] = None,
    boundary: str = "charge",
    temperature_k: float = _D["temperature_k"],
    dielectric: float = _D["dielectric"],
    specific_gravity: float = _D["specific_gravity"],
    full: bool = False,
) -> Union[list, dict]:
    """Double-layer swelling of parallel clay platelets (Gouy–Chapman, Bolt 1956).

    For each pressure (kPa) the exact plate–plate solution of the
    Poisson–Boltzmann equation: midplane potential, half-spacing and void
    ratio e = G_s ρ_w S d.

    Parameters
    ----------
    salt_molar : float
        Salt concentration of the pore fluid (mol/L).
    valence : int
        Cation valence of the symmetric salt (1: NaCl, 2: a z:z salt).
    surface_charge : float
        Surface charge density (C/m²); montmorillonite about 0.11–0.12. Give
        it or ``surface_potential_mv`` (mV), not both.
    specific_surface : float
        Specific surface (m²/g); montmorillonite about 800.
    pressures_kpa : sequence of float
        Pressures (kPa).
    boundary : "charge" or "potential"
        Surface condition during the approach.
    temperature_k, dielectric, specific_gravity : float
        The fluid and the solid.
    full : bool
        False: one dict per pressure (``pd.DataFrame(rows)`` makes a table),
        keys pressure_kpa, half_spacing_m, midplane_potential,
        midplane_potential_mv, surface_potential, void_ratio. True: the whole
        document of ``porelab clay ddl --json`` (rows under "points", the
        Debye length, the surface, the conventions).
    """
    table = _porelab.ddl(
        float(salt_molar),
        int(valence),
        None if surface_charge is None else float(surface_charge),
        None if surface_potential_mv is None else float(surface_potential_mv),
        boundary,
        float(specific_surface),
        [float(p) for p in pressures_kpa],
        float(temperature_k),
        float(dielectric),
        float(specific_gravity),
    )
    if table.get("theory_warning"):
        warnings.warn(table["theory_warning"], RuntimeWarning, stacklevel=2)
    return table if full else table["points"]


def run(
    config: Union[str, os.PathLike, None] = None,
    out: Union[str, os.PathLike] = "runs/default",
    *,
    resume: bool = False,
    resolution_study: bool = False,
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> dict:
    """The SIMSOLS experiment end to end, as ``porelab run``.

    Packs the loose and the dense sample, runs the permeameter and the
    streamlines on both, and writes the Table 1 report (report.md,
    report.json) and every stage's files under ``out``. ``config`` is a
    ``porelab run`` TOML file (None: the built-in default experiment);
    ``resume`` continues a run in ``out`` from its last finished stage, and a
    pack cut short from its checkpoint. Returns report.json as a dict. Ctrl-C
    stops it; the stages already finished stay written and can be resumed.
    ``progress`` sees a line per stage (``stage`` "run") and the updates of
    each ("deposition", "vibration", "flow", "streamlines").
    """
    _check_policy(on_not_converged)
    path = None if config is None else os.fspath(config)
    report, verdict = _porelab.run(
        path, os.fspath(out), bool(resume), bool(resolution_study), _threads(threads), progress
    )
    _verdict(verdict, on_not_converged)
    return json.loads(report)


def rev(
    config: Union[str, os.PathLike, None] = None,
    out: Union[str, os.PathLike] = "runs/rev",
    *,
    only: Optional[Sequence[str]] = None,
    resume: bool = False,
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> dict:
    """The representative elementary volume (SIMSOLS §2.4), as ``porelab rev``.

    (a) the void ratio per slice of the loose and the dense reference sample,
    (b) e_max against the mould diameter over d_min (one deposition per
    mould), (c) the permeability of central cubes against their edge; each
    with the size its rule suggests. ``config`` is a ``pack`` TOML file with a
    ``[rev]`` section (None: the built-in quick experiment with the [rev]
    defaults); ``only`` a subset of ``"slices"``, ``"emax"``, ``"cubes"``.
    ``resume`` keeps what a study in ``out`` finished (the reference sample,
    or its checkpoint; every mould and cube whose inputs are unchanged) and
    runs only the rest. Returns rev.json as a dict. Ctrl-C stops it; what is
    finished stays written and can be resumed. ``progress`` sees the
    reference sample's pack, each mould's deposition (``stage`` "e_max"),
    each cube's solve (``stage`` "cube") and a line per mould and cube
    (``stage`` "rev").
    """
    _check_policy(on_not_converged)
    path = None if config is None else os.fspath(config)
    parts = None if only is None else [str(p) for p in only]
    summary, verdict = _porelab.rev(
        path, os.fspath(out), parts, bool(resume), _threads(threads), progress
    )
    _verdict(verdict, on_not_converged)
    return json.loads(summary)


def consolidate(
    config: Union[str, os.PathLike, Mapping[str, Any], None] = None,
    out: Union[str, os.PathLike] = "runs/clay",
    *,
    resume: bool = False,
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> dict:
    """The DEM oedometer test of a clay platelet assembly, as ``porelab clay consolidate``.

    Montmorillonite platelets from a dispersed start, with mechanical contact,
    double-layer repulsion and van der Waals attraction set by the pore fluid,
    loaded and unloaded in steps; after each step the void ratio, stresses,
    fabric and the flow permeability. ``config`` is a ``clay consolidate``
    TOML file, or a dict with the same sections and keys (units in the names,
    unknown keys rejected with the file's message); None runs the built-in
    ``examples/clay_na_1e-3.toml`` (320 platelets, minutes). ``resume``
    continues a test in ``out`` from its checkpoint (after a stop, inside
    the load step it stopped in; or with load steps added).
    Returns summary.json as a dict; the files are those of the command line.
    Ctrl-C stops it; the finished steps stay written and can be resumed.
    ``progress`` (``stage`` "consolidation") sees the relaxation's
    ``message`` and a ``line`` per finished load step.
    """
    return _on_config(_porelab.consolidate, config, on_not_converged,
                      os.fspath(out), bool(resume), _threads(threads), progress)


def couple(
    config: Union[str, os.PathLike, Mapping[str, Any], None] = None,
    out: Union[str, os.PathLike] = "runs/couple",
    *,
    duration_s: Optional[float] = None,
    resume: bool = False,
    threads: int = 0,
    progress: Progress = None,
    on_not_converged: str = "warn",
) -> dict:
    """DEM spheres settling through a resolved fluid, as ``porelab couple``.

    ``config`` is a ``couple`` TOML file, or a dict with the same sections and
    keys (units in the names, unknown keys rejected with the file's message);
    None runs the built-in ``examples/settling_sphere.toml`` (ten Cate et
    al.'s E2 sphere). ``duration_s`` replaces the file's ``run.duration_s``.
    ``resume`` continues the run in ``out`` from its last checkpoint (written
    with every frame, and where Ctrl-C stops the run; only the duration may
    differ). Returns summary.json as
    a dict; the files (particles.csv, frames for ParaView, plots) are those
    of the command line. ``progress`` (``stage`` "couple") counts simulated
    ms. A bed that did not come to rest warns (or raises) ``NotConverged``.
    """
    return _on_config(_porelab.couple, config, on_not_converged, os.fspath(out),
                      None if duration_s is None else float(duration_s),
                      bool(resume), _threads(threads), progress)


def tqdm_progress(**tqdm_kwargs: Any) -> Callable[[dict], None]:
    """A ``progress`` callable that drives a tqdm bar (``pip install tqdm``).

    The bar follows streamline and pack progress by count, and the flow
    solve by iteration, with the residual in its postfix; a stage's message
    is its postfix, and lines are written above the bar::

        r = porelab.permeability(im, 1e-5, progress=porelab.tqdm_progress())
    """
    from tqdm.auto import tqdm

    state: dict = {"bar": None, "stage": None}

    def update(event: dict) -> None:
        if "line" in event:
            tqdm.write(event["line"])
            return
        stage = event.get("stage")
        bar = state["bar"]
        if bar is None or stage != state["stage"]:
            if bar is not None:
                bar.close()
            total = event.get("total")
            bar = tqdm(total=total, desc=stage, unit=event.get("unit", "it"), **tqdm_kwargs)
            state["bar"], state["stage"] = bar, stage
        # update() leaves the redrawing to tqdm's own rate limit (mininterval).
        if "iteration" in event:
            bar.set_postfix(residual=f"{event['residual']:.2e}", refresh=False)
            bar.update(event["iteration"] - bar.n)
        else:
            if event.get("message"):
                bar.set_postfix_str(event["message"], refresh=False)
            if event.get("total") is not None and bar.total != event["total"]:
                bar.total = event["total"]
            bar.update(event.get("done", bar.n) - bar.n)

    return update
