//! Analytic walls: the mould base (a horizontal plane), the mould wall (an inner
//! cylinder about the z axis, or the four sides of a rectangular box from the
//! origin), moved together by a prescribed vertical motion, and a free rigid
//! surcharge plate.

use glam::DVec3;
use std::f64::consts::PI;

/// Prescribed vertical motion of the mould (base and cylinder together).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum MouldMotion {
    /// The mould stands still.
    #[default]
    Static,
    /// u(t) = A sin(2π f (t − t₀)) for t₀ ≤ t ≤ t₀ + n/f, zero otherwise: the table
    /// stops after a whole number of cycles, at its rest position.
    Sinusoid {
        /// Amplitude A, half the double amplitude (m).
        amplitude_m: f64,
        /// Frequency f (Hz).
        frequency_hz: f64,
        /// Start time t₀ (s).
        start_s: f64,
        /// Number of cycles n.
        cycles: u64,
    },
}

impl MouldMotion {
    /// Displacement (m) and velocity (m/s) at time `t` (s).
    pub fn at(&self, t: f64) -> (f64, f64) {
        match *self {
            MouldMotion::Static => (0.0, 0.0),
            MouldMotion::Sinusoid {
                amplitude_m,
                frequency_hz,
                start_s,
                cycles,
            } => {
                let tau = t - start_s;
                if tau < 0.0 || tau > cycles as f64 / frequency_hz {
                    (0.0, 0.0)
                } else {
                    let w = 2.0 * PI * frequency_hz;
                    (
                        amplitude_m * (w * tau).sin(),
                        amplitude_m * w * (w * tau).cos(),
                    )
                }
            }
        }
    }
}

/// A free rigid plate resting on the sample: it moves along z only, under its
/// weight, an applied downward force and the contact forces of the spheres.
/// Its lower face is the contact plane (outward normal −z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plate {
    /// Height of the lower face (m).
    pub z: f64,
    /// Vertical velocity (m/s).
    pub vz: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Applied downward force in addition to the weight (N).
    pub applied_force_n: f64,
    /// Upward force of the spheres at the last evaluation (N).
    pub contact_force_n: f64,
}

/// The walls of a DEM world.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Walls {
    /// Rest height of the mould base plane (m); `None` for no base.
    pub base_z: Option<f64>,
    /// Inner radius of the mould cylinder about the z axis (m); `None` for no cylinder.
    pub cylinder_radius: Option<f64>,
    /// Edges along x and y (m) of a rectangular mould whose sides are the
    /// planes x = 0, x = Lx, y = 0, y = Ly; `None` for no side planes.
    pub box_xy: Option<[f64; 2]>,
    /// The surcharge plate, if placed.
    pub plate: Option<Plate>,
    /// Motion of the base and cylinder.
    pub motion: MouldMotion,
    /// Material index (into the world's wall materials) of the mould and the plate.
    pub material: u16,
}

/// Number of wall slots with contact history per particle: base, cylinder,
/// plate, the box side along x (x = 0 or Lx), the box side along y.
pub const WALL_SLOTS: usize = 5;

/// A sphere–wall contact found by the geometry functions: unit normal from the
/// sphere centre toward the wall, overlap and the wall's velocity.
#[derive(Clone, Copy, Debug)]
pub struct WallContact {
    /// Unit normal from the centre toward the wall (m).
    pub n: DVec3,
    /// Overlap (m).
    pub delta: f64,
    /// Velocity of the wall surface (m/s).
    pub wall_velocity: DVec3,
}

/// Sphere against the horizontal plane z = `z_plane` whose solid side lies below.
#[inline(always)]
pub fn contact_sphere_floor(pos: DVec3, r: f64, z_plane: f64, wall_vz: f64) -> Option<WallContact> {
    let delta = r - (pos.z - z_plane);
    (delta > 0.0).then_some(WallContact {
        n: DVec3::NEG_Z,
        delta,
        wall_velocity: DVec3::new(0.0, 0.0, wall_vz),
    })
}

/// Sphere against the horizontal plane z = `z_plane` whose solid side lies above.
#[inline(always)]
pub fn contact_sphere_ceiling(
    pos: DVec3,
    r: f64,
    z_plane: f64,
    wall_vz: f64,
) -> Option<WallContact> {
    let delta = r - (z_plane - pos.z);
    (delta > 0.0).then_some(WallContact {
        n: DVec3::Z,
        delta,
        wall_velocity: DVec3::new(0.0, 0.0, wall_vz),
    })
}

/// Sphere inside a cylinder of radius `radius` about the z axis.
#[inline(always)]
pub fn contact_sphere_cylinder(
    pos: DVec3,
    r: f64,
    radius: f64,
    wall_vz: f64,
) -> Option<WallContact> {
    let rho2 = pos.x * pos.x + pos.y * pos.y;
    let reach = radius - r;
    if rho2 <= reach * reach || rho2 == 0.0 {
        return None;
    }
    let rho = rho2.sqrt();
    Some(WallContact {
        n: DVec3::new(pos.x / rho, pos.y / rho, 0.0),
        delta: rho + r - radius,
        wall_velocity: DVec3::new(0.0, 0.0, wall_vz),
    })
}

/// Sphere between the planes x_a = 0 and x_a = `length` (axis `a`, 0 or 1),
/// the solid outside: the contact with the nearer plane, if any (a sphere
/// narrower than the box touches one at most).
#[inline(always)]
pub fn contact_sphere_sides(
    pos: DVec3,
    r: f64,
    a: usize,
    length: f64,
    wall_vz: f64,
) -> Option<WallContact> {
    let x = pos[a];
    let (delta, sign) = if x < r {
        (r - x, -1.0)
    } else if x > length - r {
        (x + r - length, 1.0)
    } else {
        return None;
    };
    let mut n = DVec3::ZERO;
    n[a] = sign;
    Some(WallContact {
        n,
        delta,
        wall_velocity: DVec3::new(0.0, 0.0, wall_vz),
    })
}
