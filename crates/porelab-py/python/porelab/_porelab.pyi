"""Type stubs of the native module (see porelab/__init__.py for the API)."""

from typing import Any, Callable, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str
#: The experiments' defaults (pressure_drop_pa, cells_per_diameter, the water, the ddl's).
DEFAULTS: dict[str, Any]

class FlowResult:
    """A solved permeameter or periodic cell on an image (SI units)."""

    @property
    def permeability_m2(self) -> float: """Intrinsic permeability k (m²)."""
    @property
    def hydraulic_conductivity_m_s(self) -> float: """Darcy K = k ρ g / μ (m/s)."""
    @property
    def hydraulic_conductivity_seepage_convention_m_s(self) -> float: """SIMSOLS K_s = K / n (m/s)."""
    @property
    def darcy_velocity_m_s(self) -> float: """Superficial velocity q = Q / A (m/s)."""
    @property
    def porosity(self) -> float: """Porosity of the image."""
    @property
    def void_ratio(self) -> float: """Void ratio e = n / (1 − n)."""
    @property
    def hydraulic_tortuosity(self) -> float: """Σ|u| / Σ u_axis over the sample's cell-centred velocities."""
    @property
    def reynolds_number(self) -> float: """Re = ρ q √k / μ."""
    @property
    def pressure_drop_pa(self) -> float: """Pressure drop across the sample (Pa); periodic: f L."""
    @property
    def converged(self) -> bool: """Whether the solver met its steady criterion."""
    @property
    def iterations(self) -> int: """Iterations (Stokes) or time steps (Navier–Stokes)."""
    @property
    def residual(self) -> float: """Last relative residual."""
    @property
    def impermeable_reason(self) -> Optional[str]: """Why k = 0 without a solve, or None."""
    @property
    def velocity(self) -> npt.NDArray[np.float64]:
        """Cell-centred velocity (m/s), shape (nz, ny, nx, 3), components (u_x, u_y, u_z)."""
    @property
    def pressure(self) -> npt.NDArray[np.float64]:
        """Pressure at the voxel centres (Pa), shape (nz, ny, nx); periodic: its periodic part."""
    @property
    def mode(self) -> str: """'permeameter' or 'periodic'."""
    @property
    def summary_json(self) -> str: """The summary as JSON text (keys of summary.json)."""
    def to_dict(self) -> dict[str, Any]: """The summary with the keys of the CLI's summary.json."""

class StreamlineResult:
    """Streamlines through a solved flow; points in m, columns (x, y, z)."""

    def __len__(self) -> int: ...
    @property
    def lengths(self) -> npt.NDArray[np.float64]: """Path lengths (m), shape (n,)."""
    @property
    def tortuosities(self) -> npt.NDArray[np.float64]: """Path length / sample length, shape (n,)."""
    @property
    def projected_tortuosities(self) -> npt.NDArray[np.float64]: """Shape (n, 2): the two projection planes."""
    @property
    def flux_shares(self) -> npt.NDArray[np.float64]: """Share of the inlet flux per streamline."""
    @property
    def travel_times_s(self) -> npt.NDArray[np.float64]: """Seed-to-end travel times (s)."""
    @property
    def fates(self) -> list[str]: """'outlet', 'stalled', 'wall', 'too_long', 'recirculating' or 'too_many_steps'."""
    @property
    def seeds(self) -> npt.NDArray[np.float64]: """Seeds (m), shape (n, 3)."""
    @property
    def polylines(self) -> list[npt.NDArray[np.float64]]: """One (m, 3) array per streamline (m)."""
    @property
    def lateral_axes(self) -> tuple[int, int]: """Lateral axes of the projection planes."""
    @property
    def sample_length_m(self) -> float: """Sample length along the flow axis (m)."""
    def to_dict(self) -> dict[str, Any]: """The report with the keys of the CLI's trace.json."""

class PackState:
    """One prepared state of a pack; mould axis z, base at z = 0 (m)."""

    def __len__(self) -> int: ...
    @property
    def name(self) -> str: """'loose' or 'dense'."""
    @property
    def positions(self) -> npt.NDArray[np.float64]: """Sphere centres (m), shape (N, 3)."""
    @property
    def radii(self) -> npt.NDArray[np.float64]: """Sphere radii (m), shape (N,)."""
    @property
    def void_ratio(self) -> float: """Void ratio of the sample in its mould."""
    @property
    def porosity(self) -> float: """Porosity n = e / (1 + e)."""
    @property
    def height_m(self) -> float: """Sample height (m)."""
    @property
    def coordination_number(self) -> float: """Mean sphere–sphere contacts per sphere."""
    @property
    def mould_diameter_m(self) -> float: """Inner diameter of the mould (m)."""

class PackResult:
    """A finished pack experiment."""

    loose: PackState
    dense: Optional[PackState]
    not_at_rest: Optional[str]
    out: str
    def to_dict(self) -> dict[str, Any]: """The summary with the keys of the CLI's summary.json."""

def permeability(
    image: npt.NDArray[Any], args: dict[str, Any], threads: int = 0,
    progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> FlowResult: ...
def streamlines(
    result: Union[FlowResult, str], n: int, seeding: str, tolerance_cells: float,
    keep_points: bool, threads: int = 0,
    progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> StreamlineResult: ...
def pack(
    config_path: Optional[str], config_json: Optional[str], out: str, loose_only: bool = False,
    vibration_s: Optional[float] = None, threads: int = 0,
    progress: Optional[Callable[[dict[str, Any]], Any]] = None, resume: bool = False,
) -> PackResult: ...
def ddl(
    salt_molar: float, valence: int, surface_charge: Optional[float],
    surface_potential_mv: Optional[float], boundary: str, specific_surface: float,
    pressures_kpa: list[float], temperature_k: float, dielectric: float, specific_gravity: float,
) -> dict[str, Any]: ...
def run(
    config: Optional[str], out: str, resume: bool = False, resolution_study: bool = False,
    threads: int = 0, progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> tuple[str, Optional[str]]: ...
def rev(
    config: Optional[str], out: str, only: Optional[list[str]] = None, resume: bool = False,
    threads: int = 0, progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> tuple[str, Optional[str]]: ...
def consolidate(
    config_path: Optional[str], config_json: Optional[str], out: str, resume: bool = False,
    threads: int = 0, progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> tuple[str, Optional[str]]: ...
def couple(
    config_path: Optional[str], config_json: Optional[str], out: str,
    duration_s: Optional[float] = None, resume: bool = False, threads: int = 0,
    progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> tuple[str, Optional[str]]: ...
def packing_permeability(
    positions: npt.NDArray[np.float64], radii: npt.NDArray[np.float64],
    pack_mould_m: Optional[float], args: dict[str, Any], threads: int = 0,
    progress: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> FlowResult: ...
