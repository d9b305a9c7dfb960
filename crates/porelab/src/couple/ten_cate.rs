//! The settling-sphere experiment of ten Cate et al. (2002, Physics of
//! Fluids 14, 4012): a nylon sphere, d = 15 mm, ρ_p = 1120 kg/m³, released at
//! rest with its centre 0.1275 m above the bottom of a 100 × 100 × 160 mm box
//! of silicone oil, settles and stops on the bottom.

use super::fluid::{BoxFluid, FluidParams};
use super::suspension::Suspension;
use crate::dem::{World, WorldParams};
use crate::error::Result;
use crate::material::Solid;
use glam::DVec3;

/// One of the four oils of ten Cate et al. (2002), Table 1.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Oil {
    /// Case name.
    pub name: &'static str,
    /// Density (kg/m³).
    pub density_kg_m3: f64,
    /// Dynamic viscosity (Pa s).
    pub viscosity_pa_s: f64,
    /// Terminal velocity of Table 1 (m/s), u_∞: within 0.8 % of Abraham's
    /// (1970) correlation for the sphere in unbounded oil, not a speed
    /// measured in the box (docs/findings.md; for E1 the measured trajectory
    /// gives 0.03496 m/s).
    pub terminal_velocity_m_s: f64,
}

/// The cases E1–E4 (Re = 1.5, 4.1, 11.6, 31.9).
pub const CASES: [Oil; 4] = [
    Oil {
        name: "E1",
        density_kg_m3: 970.0,
        viscosity_pa_s: 0.373,
        terminal_velocity_m_s: 0.038,
    },
    Oil {
        name: "E2",
        density_kg_m3: 965.0,
        viscosity_pa_s: 0.212,
        terminal_velocity_m_s: 0.060,
    },
    Oil {
        name: "E3",
        density_kg_m3: 962.0,
        viscosity_pa_s: 0.113,
        terminal_velocity_m_s: 0.091,
    },
    Oil {
        name: "E4",
        density_kg_m3: 960.0,
        viscosity_pa_s: 0.058,
        terminal_velocity_m_s: 0.128,
    },
];

/// Sphere diameter (m).
pub const DIAMETER_M: f64 = 0.015;
/// Sphere density (kg/m³).
pub const SPHERE_DENSITY_KG_M3: f64 = 1120.0;
/// Box (m).
pub const BOX_M: [f64; 3] = [0.1, 0.1, 0.16];
/// Release height of the centre (m).
pub const RELEASE_HEIGHT_M: f64 = 0.1275;

/// Nylon (E = 3 GPa, ν = 0.39, μ = 0.3, dry restitution 0.9).
pub fn nylon() -> Solid {
    Solid {
        youngs_modulus_pa: 3e9,
        poisson_ratio: 0.39,
        density_kg_m3: SPHERE_DENSITY_KG_M3,
        friction: 0.3,
        rolling_friction: 0.0,
        restitution: 0.9,
    }
}

/// The experiment of `oil` at `cells_per_diameter` (the box must hold whole
/// cells: 20 mm / h an integer, e.g. 6, 7.5, 12 or 15 cells per diameter).
pub fn setup(oil: &Oil, cells_per_diameter: f64, params: FluidParams) -> Result<Suspension> {
    setup_in(oil, cells_per_diameter, params, BOX_M)
}

/// [`setup`] in a box of edges `box_m` (m), the sphere released on its
/// vertical axis at the same height: to see the walls' share of the
/// settling speed.
pub fn setup_in(
    oil: &Oil,
    cells_per_diameter: f64,
    params: FluidParams,
    box_m: [f64; 3],
) -> Result<Suspension> {
    let h = DIAMETER_M / cells_per_diameter;
    let dims = box_m.map(|l| (l / h).round() as usize);
    let fluid = BoxFluid::new(
        dims,
        h,
        [false; 3],
        oil.viscosity_pa_s / oil.density_kg_m3,
        params,
    )?;
    let mut world = World::new(WorldParams::new(nylon(), Solid::glass()))?;
    world.walls.base_z = Some(0.0);
    world.walls.box_xy = Some([box_m[0], box_m[1]]);
    world.add_sphere(
        DVec3::new(0.5 * box_m[0], 0.5 * box_m[1], RELEASE_HEIGHT_M),
        0.5 * DIAMETER_M,
        0,
        0,
    );
    let limits = world.time_step_limits(0.5 * DIAMETER_M, 0.5);
    let dem_dt = limits.auto_s;
    Suspension::new(fluid, world, oil.density_kg_m3, dem_dt)
}
