//! Spheres moving rigidly inside the fluid: a sharp no-slip surface on the
//! fixed MAC grid, coupled implicitly with the spheres' motion.
//!
//! **Geometry.** A face whose centre lies inside a sphere (signed distance
//! d = |x − c| − R ≤ 0) is *covered*: its velocity is the sphere's rigid
//! velocity V = U + ω × r. A fluid face whose stencil neighbour is covered
//! sees the surface at the fraction θ = d₁/(d₁ − d₂) of the way (the
//! wall-distance model of the Stokes solver, [`crate::flow::geometry`]; 0.8 %
//! on Zick & Homsy): in the viscous stencil the neighbour becomes the ghost
//! value that puts V on the surface, which adds ν/h² (1/θ − 1)(u − V) to the
//! face's viscous term; it is stiff (θ down to 0.1) and taken implicitly over
//! the whole step (backward Euler), the rest by Crank–Nicolson. θ moves continuously with the sphere, so the drag does
//! not jump as the sphere crosses cells. The faces are found every fluid step
//! over each sphere's bounding box only.
//!
//! **Coupling.** The covered faces are not unknowns: they follow the sphere's
//! velocity, which is. The Crank–Nicolson viscous system of the fluid and
//! the Newton equations of the spheres are solved together, as the
//! minimiser of one convex energy (the rigid constraint of the fictitious
//! domain method, Glowinski et al. 1999):
//!
//! Φ = Σ_faces ½ u·(I − κ∇²)u − b·u + Σ_walls ½ β (u − V)² + ½ Mₑ |U − Uⁿ|² + ½ Iₑ |ω − ωⁿ|² − Δt (F·U + T·ω)/(ρ_f h³),
//!
//! where the covered faces carry the fluid inside the sphere and
//! Mₑ = m/(ρ_f h³) − N, Iₑ = I/(ρ_f h³) − J are the sphere's mass and moment
//! of inertia beyond that fluid's (N covered faces, J their moment of
//! inertia; in units of cells). The total inertia stays m/(ρ_f h³) > 0 for
//! any density ratio, so the system is symmetric positive definite and
//! conjugate gradients solve it; nothing divides by m − ρ_f V_p, and the
//! step is not limited by the density ratio or by the surface's stiffness.
//! The fluid inside a sphere is its own fluid, advected and projected with
//! the rest (Kempe & Fröhlich 2012), so the pressure reaches the sphere
//! through it.
//!
//! **Momentum.** The viscous and advective operators conserve momentum on a
//! periodic grid and the wall terms act and react, so over every step
//! ρ_f h³ Σ Δu + ρ_f h³ Σ Mₑ ΔU = Δt (Σ F + ρ_f a V_box): the fluid receives
//! exactly what the spheres lose. The hydrodynamic force on a sphere is
//! F_h = m ΔU/Δt − F_ext (for a held sphere, the impulse its constraint
//! absorbs, over Δt), held over the DEM sub-steps of the fluid step.
//!
//! Gravity acts on the spheres only, as the buoyant weight (m − ρ_f V_p) g;
//! the fluid's pressure is the deviation from hydrostatic.

use super::fluid::BoxFluid;
use crate::error::{Error, Result};
use crate::flow::geometry::THETA_MIN;
use crate::flow::multigrid::Boundary;
use crate::numerics::{chunked_sum, linear_index};
use glam::{DMat3, DVec3};

/// A rigid sphere in the fluid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Centre (m).
    pub pos: DVec3,
    /// Velocity (m/s).
    pub vel: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Whether the velocity is prescribed (the fluid does not move it).
    pub held: bool,
}

impl Body {
    /// A free sphere of density `density` (kg/m³) at rest.
    pub fn free(pos: DVec3, radius: f64, density: f64) -> Self {
        Body {
            pos,
            vel: DVec3::ZERO,
            omega: DVec3::ZERO,
            radius,
            mass: density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            held: false,
        }
    }

    /// A sphere held at `pos` with the velocity `vel` (m/s).
    pub fn held(pos: DVec3, radius: f64, vel: DVec3) -> Self {
        Body {
            pos,
            vel,
            omega: DVec3::ZERO,
            radius,
            mass: f64::INFINITY,
            held: true,
        }
    }

    /// Moment of inertia about the centre, ⅖ m R² (kg m²).
    pub fn inertia(&self) -> f64 {
        0.4 * self.mass * self.radius * self.radius
    }

    /// Volume (m³).
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }
}

/// The fluid's action on a body over one step.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Hydro {
    /// Hydrodynamic force (N), held over the step.
    pub force: DVec3,
    /// Hydrodynamic torque about the centre (N m).
    pub torque: DVec3,
    /// Velocity at the end of the step without contacts (m/s).
    pub velocity: DVec3,
    /// Angular velocity at the end of the step without contacts (rad/s).
    pub omega: DVec3,
}

/// The faces one sphere acts on, per component: covered faces (linear
/// index, offset from the centre) and fluid faces next to them (index,
/// offset, Σ (1/θ − 1) over their covered neighbours).
#[derive(Clone, Debug, Default)]
struct Faces {
    covered: [Vec<(usize, DVec3)>; 3],
    wall: [Vec<(usize, DVec3, f64)>; 3],
}

/// The spheres in the fluid, and the forces on them.
#[derive(Clone, Debug, Default)]
pub struct Immersed {
    /// The spheres, at the start of the step.
    pub bodies: Vec<Body>,
    /// External force (N) and torque (N m) on each sphere over the step.
    pub external: Vec<(DVec3, DVec3)>,
    /// Fluid density (kg/m³).
    pub rho_f: f64,
    /// What the fluid did to each sphere in the last step.
    pub hydro: Vec<Hydro>,
    faces: Vec<Faces>,
    /// Per component and face: 1 + the index of the sphere covering it, 0 in
    /// the fluid.
    owner: [Vec<u32>; 3],
    work: Work,
}

/// The CG unknowns: the fluid faces and six velocities per free sphere (U,
/// then ω R so that every unknown is a velocity).
#[derive(Clone, Debug, Default)]
struct State {
    u: [Vec<f64>; 3],
    d: Vec<[f64; 6]>,
}

/// The solve's vectors, kept between steps (no allocation per step).
#[derive(Clone, Debug, Default)]
struct Work {
    b: State,
    inv: State,
    q: State,
    r: State,
    z: State,
    p: State,
    y: [Vec<f64>; 3],
}

impl State {
    /// `len` faces per component and `spheres` free spheres, contents
    /// unspecified.
    fn fit(&mut self, len: usize, spheres: usize) {
        for u in &mut self.u {
            u.resize(len, 0.0);
        }
        self.d.resize(spheres, [0.0; 6]);
    }

    /// self = x.
    fn assign(&mut self, x: &State) {
        for (a, b) in self.u.iter_mut().zip(&x.u) {
            a.copy_from_slice(b);
        }
        self.d.copy_from_slice(&x.d);
    }

    fn dot(&self, o: &State) -> f64 {
        let len = self.u[0].len();
        let faces = chunked_sum(len, |m| {
            [self.u[0][m] * o.u[0][m] + self.u[1][m] * o.u[1][m] + self.u[2][m] * o.u[2][m]]
        })[0];
        faces
            + self
                .d
                .iter()
                .zip(&o.d)
                .map(|(p, q)| p.iter().zip(q).map(|(x, y)| x * y).sum::<f64>())
                .sum::<f64>()
    }

    /// self += s x.
    fn axpy(&mut self, s: f64, x: &State) {
        use rayon::prelude::*;
        for (a, b) in self.u.iter_mut().zip(&x.u) {
            a.par_iter_mut().zip(b).for_each(|(a, b)| *a += s * b);
        }
        for (a, b) in self.d.iter_mut().zip(&x.d) {
            for (a, b) in a.iter_mut().zip(b) {
                *a += s * b;
            }
        }
    }

    /// self = x + s self.
    fn xpay(&mut self, x: &State, s: f64) {
        use rayon::prelude::*;
        for (a, b) in self.u.iter_mut().zip(&x.u) {
            a.par_iter_mut().zip(b).for_each(|(a, b)| *a = b + s * *a);
        }
        for (a, b) in self.d.iter_mut().zip(&x.d) {
            for (a, b) in a.iter_mut().zip(b) {
                *a = b + s * *a;
            }
        }
    }

    /// self = x ∘ w.
    fn scaled(&mut self, x: &State, w: &State) {
        use rayon::prelude::*;
        for a in 0..3 {
            self.u[a]
                .par_iter_mut()
                .zip(&x.u[a])
                .zip(&w.u[a])
                .for_each(|((o, x), w)| *o = x * w);
        }
        for ((o, x), w) in self.d.iter_mut().zip(&x.d).zip(&w.d) {
            for k in 0..6 {
                o[k] = x[k] * w[k];
            }
        }
    }
}

/// What the coupled operator needs besides the spheres: the fluid, κ = ½νΔt,
/// the free spheres and their excess mass and moment of inertia (cells).
#[derive(Clone, Copy)]
struct System<'a> {
    fluid: &'a BoxFluid,
    kappa: f64,
    free: &'a [usize],
    excess: &'a [(DVec3, DMat3)],
    /// Per sphere: its position in `free`, or `usize::MAX` when held.
    unknown: &'a [usize],
}

/// (r/R) × e_a: the derivative of (ω × r)_a with respect to ω R.
#[inline]
fn spin_arm(r: DVec3, radius: f64, a: usize) -> DVec3 {
    let e = DVec3::from_array(std::array::from_fn(|q| (q == a) as u8 as f64));
    (r / radius).cross(e)
}

/// The rigid velocity component `a` at offset `r` of the unknowns `d`.
#[inline]
fn rigid(d: &[f64; 6], r: DVec3, radius: f64, a: usize) -> f64 {
    d[a] + DVec3::new(d[3], d[4], d[5]).dot(spin_arm(r, radius, a))
}

impl Immersed {
    /// No spheres: the fluid alone.
    pub fn none() -> Self {
        Immersed::default()
    }

    /// The spheres `bodies` in a fluid of density `rho_f` (kg/m³), without
    /// external forces.
    pub fn new(bodies: Vec<Body>, rho_f: f64) -> Self {
        Immersed {
            external: vec![(DVec3::ZERO, DVec3::ZERO); bodies.len()],
            bodies,
            rho_f,
            ..Default::default()
        }
    }

    /// Covered faces of each component of sphere `i` in the last step.
    pub fn covered_count(&self, i: usize) -> [usize; 3] {
        std::array::from_fn(|a| self.faces[i].covered[a].len())
    }

    /// The excess mass Mₑ = m/(ρ_f h³) − N of sphere `i` per component, in
    /// cells, for the faces of the last step.
    pub fn excess_mass(&self, i: usize, h: f64) -> DVec3 {
        let cells = self.bodies[i].mass / (self.rho_f * h.powi(3));
        DVec3::from_array(std::array::from_fn(|a| {
            cells - self.faces[i].covered[a].len() as f64
        }))
    }

    /// Puts the rigid velocity of each sphere, (U, ω) in `motion` (in the
    /// order of [`Self::bodies`]), into its covered faces of `u` (after the
    /// contacts changed it: the fluid inside a sphere is part of it).
    pub fn set_rigid(&self, u: &mut [Vec<f64>; 3], motion: &[(DVec3, DVec3)]) {
        for (f, &(vel, omega)) in self.faces.iter().zip(motion) {
            for (a, ua) in u.iter_mut().enumerate() {
                for &(m, r) in &f.covered[a] {
                    ua[m] = vel[a] + omega.cross(r)[a];
                }
            }
        }
    }

    /// Visits the active faces of component `a` within `reach` of `centre`:
    /// `f(unwrapped index, linear index, offset from the centre)`.
    fn visit(
        fluid: &BoxFluid,
        a: usize,
        centre: DVec3,
        reach: f64,
        mut f: impl FnMut([isize; 3], usize, DVec3),
    ) {
        let h = fluid.h();
        // Face a of cell c sits at (c + ½ − ½ e_a) h.
        let offset = |b: usize| if b == a { 0.0 } else { 0.5 };
        let lo: [isize; 3] =
            std::array::from_fn(|b| ((centre[b] - reach) / h - offset(b)).floor() as isize);
        let hi: [isize; 3] =
            std::array::from_fn(|b| ((centre[b] + reach) / h - offset(b)).ceil() as isize);
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let ci = [i, j, k];
                    if let Some(m) = Self::wrap(fluid, a, ci) {
                        let x = DVec3::from_array(std::array::from_fn(|b| {
                            (ci[b] as f64 + offset(b)) * h
                        }));
                        f(ci, m, x - centre);
                    }
                }
            }
        }
    }

    /// The linear index of unwrapped face `ci` of component `a`, if it is an
    /// active face of the grid (periodic axes wrap).
    #[inline]
    fn wrap(fluid: &BoxFluid, a: usize, ci: [isize; 3]) -> Option<usize> {
        let n = fluid.dims();
        let mut c = [0usize; 3];
        for b in 0..3 {
            let nb = n[b] as isize;
            if fluid.field.bc[b] == Boundary::Periodic {
                c[b] = ci[b].rem_euclid(nb) as usize;
            } else if ci[b] < 0 || ci[b] >= nb {
                return None;
            } else {
                c[b] = ci[b] as usize;
            }
        }
        fluid.is_active(a, c).then(|| linear_index(n, c))
    }

    /// Finds the covered and wall faces of every sphere at its current
    /// position. A face inside two overlapping spheres belongs to the first.
    fn locate(&mut self, fluid: &BoxFluid) {
        let len = fluid.field.u[0].len();
        for a in 0..3 {
            if self.owner[a].len() != len {
                self.owner[a] = vec![0; len];
            } else {
                for f in &self.faces {
                    for &(m, _) in &f.covered[a] {
                        self.owner[a][m] = 0;
                    }
                }
            }
        }
        self.faces = vec![Faces::default(); self.bodies.len()];
        let h = fluid.h();
        for (i, b) in self.bodies.iter().enumerate() {
            for a in 0..3 {
                let (owner, covered) = (&mut self.owner[a], &mut self.faces[i].covered[a]);
                Self::visit(fluid, a, b.pos, b.radius + h, |_, m, r| {
                    if r.length() <= b.radius && owner[m] == 0 {
                        owner[m] = i as u32 + 1;
                        covered.push((m, r));
                    }
                });
            }
        }
        for (i, b) in self.bodies.iter().enumerate() {
            for a in 0..3 {
                let owner = &self.owner[a];
                let wall = &mut self.faces[i].wall[a];
                Self::visit(fluid, a, b.pos, b.radius + h, |ci, m, r| {
                    let d1 = r.length() - b.radius;
                    if d1 <= 0.0 || owner[m] != 0 {
                        return;
                    }
                    let mut w = 0.0;
                    for q in 0..3 {
                        for s in [-1isize, 1] {
                            let mut cq = ci;
                            cq[q] += s;
                            match Self::wrap(fluid, a, cq) {
                                Some(mq) if owner[mq] == i as u32 + 1 => {
                                    let mut rq = r;
                                    rq[q] += s as f64 * h;
                                    let d2 = rq.length() - b.radius;
                                    let theta = (d1 / (d1 - d2)).clamp(THETA_MIN, 1.0);
                                    w += 1.0 / theta - 1.0;
                                }
                                _ => {}
                            }
                        }
                    }
                    if w > 0.0 {
                        wall.push((m, r, w));
                    }
                });
            }
        }
    }

    /// The viscous operator with the spheres' constraint applied to `x`:
    /// `y` is scratch (the full face field with the covered faces set from
    /// the free spheres' unknowns; held spheres' covered faces 0).
    fn apply(&self, sys: &System, x: &State, y: &mut [Vec<f64>; 3], out: &mut State) {
        // The wall term, implicit over the whole step: β = νΔt w/h² = 2κ w/h².
        let System {
            fluid,
            kappa,
            free,
            excess,
            unknown,
        } = *sys;
        let kh = 2.0 * kappa / (fluid.h() * fluid.h());
        for (ya, xa) in y.iter_mut().zip(&x.u) {
            ya.copy_from_slice(xa);
        }
        for (k, &i) in free.iter().enumerate() {
            let r_b = self.bodies[i].radius;
            for (a, ya) in y.iter_mut().enumerate() {
                for &(m, r) in &self.faces[i].covered[a] {
                    ya[m] = rigid(&x.d[k], r, r_b, a);
                }
            }
        }
        fluid.viscous_apply(kappa, y, &mut out.u);
        for (i, f) in self.faces.iter().enumerate() {
            let r_b = self.bodies[i].radius;
            let k = unknown[i];
            let mut od = [0.0; 6];
            for a in 0..3 {
                for &(m, r, w) in &f.wall[a] {
                    let beta = kh * w;
                    if k == usize::MAX {
                        out.u[a][m] += beta * y[a][m];
                    } else {
                        let diff = y[a][m] - rigid(&x.d[k], r, r_b, a);
                        out.u[a][m] += beta * diff;
                        od[a] -= beta * diff;
                        let s = spin_arm(r, r_b, a) * (beta * diff);
                        od[3] -= s.x;
                        od[4] -= s.y;
                        od[5] -= s.z;
                    }
                }
                if k != usize::MAX {
                    for &(m, r) in &f.covered[a] {
                        let v = out.u[a][m];
                        od[a] += v;
                        let s = spin_arm(r, r_b, a) * v;
                        od[3] += s.x;
                        od[4] += s.y;
                        od[5] += s.z;
                    }
                }
                for &(m, _) in &f.covered[a] {
                    out.u[a][m] = 0.0;
                }
            }
            if k != usize::MAX {
                let (mass, inertia) = excess[k];
                let d = &x.d[k];
                let spin = inertia * DVec3::new(d[3], d[4], d[5]);
                for a in 0..3 {
                    od[a] += mass[a] * d[a];
                    od[3 + a] += spin[a];
                }
                out.d[k] = od;
            }
        }
    }

    /// Solves the Crank–Nicolson viscous system (I − κ∇²)û = `rhs` of the
    /// fluid together with the free spheres' velocities over the step `dt`
    /// (s), from the guess `x` (the fluid's velocity), which receives û with
    /// the covered faces moving rigidly. Fills [`Self::hydro`]; returns the
    /// CG iterations.
    pub(crate) fn solve(
        &mut self,
        fluid: &BoxFluid,
        kappa: f64,
        dt: f64,
        rhs: &[Vec<f64>; 3],
        x: &mut [Vec<f64>; 3],
    ) -> Result<usize> {
        self.locate(fluid);
        let h = fluid.h();
        let cell = h.powi(3);
        let kh = 2.0 * kappa / (h * h);
        let rho = self.rho_f;
        if !self.bodies.is_empty() {
            crate::error::require_positive("fluid density (kg/m³)", rho)?;
        }
        let free: Vec<usize> = (0..self.bodies.len())
            .filter(|&i| !self.bodies[i].held)
            .collect();
        let excess: Vec<(DVec3, DMat3)> = free
            .iter()
            .map(|&i| {
                let b = &self.bodies[i];
                let mut j = DMat3::ZERO;
                for a in 0..3 {
                    for &(_, r) in &self.faces[i].covered[a] {
                        let s = spin_arm(r, b.radius, a);
                        j += DMat3::from_cols(s * s.x, s * s.y, s * s.z);
                    }
                }
                let inertia = DMat3::from_diagonal(DVec3::splat(
                    b.inertia() / (rho * cell * b.radius * b.radius),
                )) - j;
                (self.excess_mass(i, h), inertia)
            })
            .collect();
        let held_velocity = |b: &Body, r: DVec3, a: usize| b.vel[a] + b.omega.cross(r)[a];

        // Right-hand side: the fluid's, less the held spheres' rigid motion
        // (lifted), and the free spheres' momentum equations.
        let len = rhs[0].len();
        let mut w = std::mem::take(&mut self.work);
        for s in [&mut w.b, &mut w.inv, &mut w.q, &mut w.r, &mut w.z, &mut w.p] {
            s.fit(len, free.len());
        }
        for y in &mut w.y {
            y.resize(len, 0.0);
        }
        let b = &mut w.b;
        for (b, r) in b.u.iter_mut().zip(rhs) {
            b.copy_from_slice(r);
        }
        let moving_held = self
            .bodies
            .iter()
            .any(|b| b.held && (b.vel != DVec3::ZERO || b.omega != DVec3::ZERO));
        if moving_held {
            // The lift l and (I − κ∇²) l in two of the CG's vectors.
            let (l, al) = (&mut w.r.u, &mut w.q.u);
            l.iter_mut().for_each(|v| v.fill(0.0));
            for (body, f) in self.bodies.iter().zip(&self.faces).filter(|(b, _)| b.held) {
                for (a, la) in l.iter_mut().enumerate() {
                    for &(m, r) in &f.covered[a] {
                        la[m] = held_velocity(body, r, a);
                    }
                }
            }
            fluid.viscous_apply(kappa, l, al);
            for (ba, la) in b.u.iter_mut().zip(al.iter()) {
                ba.iter_mut().zip(la).for_each(|(b, l)| *b -= l);
            }
        }
        let mut k = 0;
        for (i, (body, f)) in self.bodies.iter().zip(&self.faces).enumerate() {
            if body.held {
                for a in 0..3 {
                    for &(m, r, w) in &f.wall[a] {
                        b.u[a][m] += kh * w * held_velocity(body, r, a);
                    }
                }
                continue;
            }
            let (mass, inertia) = excess[k];
            let (force, torque) = self.external[i];
            let spin = body.omega * body.radius;
            let ispin = inertia * spin;
            let mut d = [0.0; 6];
            for a in 0..3 {
                for &(m, r) in &f.covered[a] {
                    d[a] += rhs[a][m];
                    let s = spin_arm(r, body.radius, a) * rhs[a][m];
                    d[3] += s.x;
                    d[4] += s.y;
                    d[5] += s.z;
                }
                d[a] += mass[a] * body.vel[a] + dt * force[a] / (rho * cell);
                d[3 + a] += ispin[a] + dt * torque[a] / (rho * cell * body.radius);
            }
            b.d[k] = d;
            k += 1;
        }
        for f in &self.faces {
            for a in 0..3 {
                for &(m, _) in &f.covered[a] {
                    b.u[a][m] = 0.0;
                }
            }
        }

        // Jacobi preconditioner: the fluid's diagonal plus the wall terms;
        // the spheres' from the covered and wall faces' diagonals.
        let inv = &mut w.inv;
        fluid.viscous_diagonal(kappa, &mut inv.u);
        for (k, &i) in free.iter().enumerate() {
            let (body, f) = (&self.bodies[i], &self.faces[i]);
            let (mass, inertia) = excess[k];
            let mut dd = [0.0; 6];
            for a in 0..3 {
                // The wall faces' β and the covered faces' diagonals, moved
                // onto U and ω R.
                let weighted = f.wall[a]
                    .iter()
                    .map(|&(_, r, w)| (r, kh * w))
                    .chain(f.covered[a].iter().map(|&(m, r)| (r, inv.u[a][m])));
                for (r, d) in weighted {
                    let s = spin_arm(r, body.radius, a);
                    dd[a] += d;
                    for q in 0..3 {
                        dd[3 + q] += d * s[q] * s[q];
                    }
                }
                dd[a] += mass[a];
                dd[3 + a] += inertia.col(a)[a];
            }
            inv.d[k] = dd.map(|v| if v > 0.0 { 1.0 / v } else { 1.0 });
        }
        for f in &self.faces {
            for a in 0..3 {
                for &(m, _, w) in &f.wall[a] {
                    inv.u[a][m] += kh * w;
                }
                for &(m, _) in &f.covered[a] {
                    inv.u[a][m] = 0.0;
                }
            }
        }
        for ia in inv.u.iter_mut() {
            for v in ia.iter_mut() {
                *v = if *v > 0.0 { 1.0 / *v } else { 0.0 };
            }
        }

        // The guess: the fluid's velocity, the spheres' velocities.
        let mut sol = State {
            u: std::mem::take(x),
            d: free
                .iter()
                .map(|&i| {
                    let b = &self.bodies[i];
                    let s = b.omega * b.radius;
                    [b.vel.x, b.vel.y, b.vel.z, s.x, s.y, s.z]
                })
                .collect(),
        };
        for (ua, ia) in sol.u.iter_mut().zip(&w.inv.u) {
            for (u, i) in ua.iter_mut().zip(ia) {
                if *i == 0.0 {
                    *u = 0.0;
                }
            }
        }
        let mut unknown = vec![usize::MAX; self.bodies.len()];
        for (k, &i) in free.iter().enumerate() {
            unknown[i] = k;
        }
        let sys = System {
            fluid,
            kappa,
            free: &free,
            excess: &excess,
            unknown: &unknown,
        };
        let iterations = self.conjugate_gradients(&sys, &mut w, &mut sol);
        self.work = w;
        let iterations = iterations?;

        // û with the covered faces moving rigidly, and the forces.
        let mut u = sol.u;
        let mut k = 0;
        self.hydro = vec![Hydro::default(); self.bodies.len()];
        for (i, (body, f)) in self.bodies.iter().zip(&self.faces).enumerate() {
            if body.held {
                for (a, ua) in u.iter_mut().enumerate() {
                    for &(m, r) in &f.covered[a] {
                        ua[m] = held_velocity(body, r, a);
                    }
                }
                continue;
            }
            let d = sol.d[k];
            for (a, ua) in u.iter_mut().enumerate() {
                for &(m, r) in &f.covered[a] {
                    ua[m] = rigid(&d, r, body.radius, a);
                }
            }
            let velocity = DVec3::new(d[0], d[1], d[2]);
            let omega = DVec3::new(d[3], d[4], d[5]) / body.radius;
            let (force, torque) = self.external[i];
            self.hydro[i] = Hydro {
                force: body.mass * (velocity - body.vel) / dt - force,
                torque: body.inertia() * (omega - body.omega) / dt - torque,
                velocity,
                omega,
            };
            k += 1;
        }
        // A held sphere's force: the impulse its constraint absorbs,
        // −[Σ_covered ((I − κ∇²)û − b) − Σ_wall β (û − V)] ρ_f h³ / Δt.
        let n = fluid.dims();
        for (i, (body, f)) in self.bodies.iter().zip(&self.faces).enumerate() {
            if !body.held {
                continue;
            }
            let (mut force, mut torque) = (DVec3::ZERO, DVec3::ZERO);
            for a in 0..3 {
                let e = DVec3::from_array(std::array::from_fn(|q| (q == a) as u8 as f64));
                for &(m, r) in &f.covered[a] {
                    let c = crate::numerics::coords(n, m);
                    let res = fluid.viscous_apply_at(kappa, &u[a], a, c, m) - rhs[a][m];
                    force -= e * res;
                    torque -= r.cross(e) * res;
                }
                for &(m, r, w) in &f.wall[a] {
                    let res = kh * w * (u[a][m] - held_velocity(body, r, a));
                    force += e * res;
                    torque += r.cross(e) * res;
                }
            }
            let scale = rho * cell / dt;
            self.hydro[i] = Hydro {
                force: force * scale,
                torque: torque * scale,
                velocity: body.vel,
                omega: body.omega,
            };
        }
        *x = u;
        Ok(iterations)
    }

    /// Preconditioned CG on the coupled system from the guess in `sol`.
    fn conjugate_gradients(&self, sys: &System, w: &mut Work, sol: &mut State) -> Result<usize> {
        let Work {
            b,
            inv,
            q,
            r,
            z,
            p,
            y,
        } = w;
        let b_norm = b.dot(b).sqrt();
        if b_norm == 0.0 {
            sol.u
                .iter_mut()
                .for_each(|u| u.iter_mut().for_each(|v| *v = 0.0));
            sol.d.iter_mut().for_each(|d| *d = [0.0; 6]);
            return Ok(0);
        }
        let fluid = sys.fluid;
        self.apply(sys, sol, y, q);
        r.assign(b);
        r.axpy(-1.0, q);
        z.scaled(r, inv);
        p.assign(z);
        let mut rz = r.dot(z);
        let tolerance = fluid.viscous_tolerance() * b_norm;
        for it in 0..2000 {
            if r.dot(r).sqrt() <= tolerance {
                return Ok(it);
            }
            self.apply(sys, p, y, q);
            let alpha = rz / p.dot(q);
            if !alpha.is_finite() {
                return Err(Error::Numerical {
                    solver: "viscous CG of the coupled fluid".into(),
                    iteration: fluid.steps,
                    quantity: "step length".into(),
                    value: alpha.to_string(),
                    cause: "a velocity became NaN or infinite: lower the CFL number".into(),
                });
            }
            sol.axpy(alpha, p);
            r.axpy(-alpha, q);
            z.scaled(r, inv);
            let rz_new = r.dot(z);
            p.xpay(z, rz_new / rz);
            rz = rz_new;
        }
        Err(Error::Numerical {
            solver: "viscous CG of the coupled fluid".into(),
            iteration: fluid.steps,
            quantity: "relative residual".into(),
            value: format!("{:e}", r.dot(r).sqrt() / b_norm),
            cause: "2000 iterations without convergence".into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::couple::fluid::FluidParams;
    use std::f64::consts::PI;

    /// Dimensionless drag of a simple-cubic array, the Sangani & Acrivos
    /// (1982) fit of Hasimoto's (1959) series: K(c) = 1/(1 − 1.7601 c^⅓ + c −
    /// 1.5593 c² + 3.9799 c^{7/3} − 3.0734 c^{8/3}).
    fn k_hasimoto(c: f64) -> f64 {
        1.0 / (1.0 - 1.7601 * c.cbrt() + c - 1.5593 * c * c + 3.9799 * c.powf(7.0 / 3.0)
            - 3.0734 * c.powf(8.0 / 3.0))
    }

    /// A sphere held at rest in a periodic box (a simple-cubic array) with
    /// the fluid driven by a body force g, marched to steady state with the
    /// step νΔt/h² = `dt_factor`: returns K/K(c) − 1, with K = F/(6πμaq)
    /// from the drag F and the superficial velocity q, and the drag over
    /// the body force on the box − 1 (the momentum balance).
    fn periodic_drag(cells_per_diameter: f64, n: usize, dt_factor: f64) -> (f64, f64) {
        let l = 1.0;
        let h = l / n as f64;
        let a = 0.5 * cells_per_diameter * h;
        let c = 4.0 / 3.0 * PI * a.powi(3) / l.powi(3);
        let (nu, rho, g) = (1.0, 1.0, 1.0);
        let params = FluidParams {
            max_dt_s: dt_factor * h * h / nu,
            ..FluidParams::default()
        };
        let mut fl = BoxFluid::new([n; 3], h, [true; 3], nu, params).unwrap();
        let body = Body::held(DVec3::splat(0.5 * l + 0.1 * h), a, DVec3::ZERO);
        let mut immersed = Immersed::new(vec![body], rho);
        let mut q_old = 0.0;
        for step in 0..20_000 {
            let dt = fl.stable_dt();
            fl.step(dt, DVec3::new(0.0, 0.0, g), &mut immersed).unwrap();
            let q = fl.field.u[2].iter().sum::<f64>() / fl.field.u[2].len() as f64;
            if step > 10 && ((q - q_old) / q).abs() < 1e-8 {
                break;
            }
            q_old = q;
        }
        let drag = immersed.hydro[0].force.z;
        let k = drag / (6.0 * PI * rho * nu * a * q_old);
        let balance = drag / (rho * g * l.powi(3)) - 1.0;
        eprintln!(
            "periodic sphere, {cells_per_diameter} cells/d on {n}³, c = {c:.4}, νΔt/h² = \
             {dt_factor}: K = {k:.4}, Hasimoto {:.4} ({:+.2} %), drag / body force − 1 = \
             {balance:+.1e}, {} steps",
            k_hasimoto(c),
            100.0 * (k / k_hasimoto(c) - 1.0),
            fl.steps,
        );
        (k / k_hasimoto(c) - 1.0, balance)
    }

    /// Issue #12: the Stokes drag of a sphere in a periodic box against
    /// Hasimoto's correction within 3 % (8 cells per diameter, c = 0.0335
    /// on 20³; −1.65 %, and −3.0 % at 6.4 cells per diameter), for steps
    /// νΔt/h² of 0.5 and 2 alike (the steady drag does not
    /// depend on the step); at steady state the drag equals the body force
    /// on the box (all the momentum the fluid receives goes to the sphere).
    #[test]
    fn periodic_stokes_drag_matches_hasimoto() {
        for dt_factor in [0.5, 2.0] {
            let (e, balance) = periodic_drag(8.0, 20, dt_factor);
            assert!(e.abs() < 0.03, "K off by {:+.2} %", 100.0 * e);
            assert!(balance.abs() < 1e-6, "{balance:e}");
        }
    }

    /// Moves the free bodies by their new velocities over `dt` (what the
    /// DEM does without contacts).
    fn advance(immersed: &mut Immersed, dt: f64) {
        for (b, hy) in immersed.bodies.iter_mut().zip(&immersed.hydro) {
            if !b.held {
                b.vel = hy.velocity;
                b.omega = hy.omega;
                b.pos += dt * b.vel;
            }
        }
    }

    fn max_abs(u: &[Vec<f64>; 3]) -> f64 {
        u.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// Momentum balance, every step: a heavy sphere pushed and spun through
    /// a periodic box (so that it crosses faces) gives the fluid exactly the
    /// momentum it loses, ρ_f h³ Σ Δu + ρ_f h³ Mₑ ΔU = Δt F_ext, to 1e-8 of
    /// the impulse (the viscous solve's residual is 1e-10 of the fluid's
    /// momentum).
    #[test]
    fn the_fluid_receives_what_the_sphere_loses_every_step() {
        let n = 16;
        let h = 1.0 / n as f64;
        let mut fl = BoxFluid::new([n; 3], h, [true; 3], 0.05, FluidParams::default()).unwrap();
        let rho = 1.0;
        let mut body = Body::free(DVec3::splat(0.43), 3.2 * h, 1.5 * rho);
        body.vel = DVec3::new(0.3, -0.1, 0.2);
        let mut immersed = Immersed::new(vec![body], rho);
        let push = DVec3::new(0.02, 0.01, -0.03);
        immersed.external[0] = (push, DVec3::new(0.0, 0.0, 1e-3));
        let cell = h.powi(3);
        for _ in 0..12 {
            let dt = fl.stable_dt().min(0.02);
            let before: DVec3 =
                DVec3::from_array(std::array::from_fn(|a| fl.field.u[a].iter().sum::<f64>()));
            let v0 = immersed.bodies[0].vel;
            fl.step(dt, DVec3::ZERO, &mut immersed).unwrap();
            let after: DVec3 =
                DVec3::from_array(std::array::from_fn(|a| fl.field.u[a].iter().sum::<f64>()));
            let excess = immersed.excess_mass(0, h);
            let dv = immersed.hydro[0].velocity - v0;
            let imbalance = rho * cell * (after - before) + rho * cell * excess * dv - dt * push;
            assert!(
                imbalance.length() < 1e-8 * dt * push.length(),
                "imbalance {imbalance:?} of {:?}",
                dt * push
            );
            advance(&mut immersed, dt);
        }
        assert!(immersed.bodies[0].omega.z > 0.0);
    }

    /// A neutrally buoyant sphere carried by a uniform flow moves with it and
    /// leaves it uniform (Galilean invariance) while it crosses faces, to
    /// 1e-9 of the speed.
    #[test]
    fn a_neutrally_buoyant_sphere_moves_with_a_uniform_flow() {
        let n = 16;
        let h = 1.0 / n as f64;
        let mut fl = BoxFluid::new([n; 3], h, [true; 3], 0.01, FluidParams::default()).unwrap();
        let u0 = DVec3::new(1.0, 0.5, -0.25);
        for a in 0..3 {
            fl.field.u[a].iter_mut().for_each(|v| *v = u0[a]);
        }
        let rho = 1.0;
        let mut body = Body::free(DVec3::new(0.5, 0.47, 0.52), 3.3 * h, rho);
        body.vel = u0;
        let mut immersed = Immersed::new(vec![body], rho);
        let start = immersed.bodies[0].pos;
        while fl.time < 0.2 {
            let dt = fl.stable_dt();
            fl.step(dt, DVec3::ZERO, &mut immersed).unwrap();
            advance(&mut immersed, dt);
        }
        let b = immersed.bodies[0];
        assert!((b.vel - u0).length() < 1e-9, "sphere velocity {:?}", b.vel);
        assert!(b.omega.length() < 1e-9, "spin {:?}", b.omega);
        let moved = b.pos - start;
        assert!(moved.length() > 2.0 * h);
        let dev: [Vec<f64>; 3] =
            std::array::from_fn(|a| fl.field.u[a].iter().map(|v| v - u0[a]).collect());
        assert!(max_abs(&dev) < 1e-9, "fluid deviates by {}", max_abs(&dev));
    }

    /// A sphere at rest in a fluid at rest stays at rest (gravity acts on
    /// the sphere only, as its buoyant weight: no force, no motion, exactly).
    /// Held in a closed box whose fluid carries gravity instead, the first
    /// step's splitting error makes currents of 0.49 g Δt near the sphere;
    /// they decay monotonically, slowly (e-folding about 110 steps: the
    /// pressure inside the sphere converges like an Uzawa iteration), to
    /// 1.6e-4 g Δt after 200 steps (asserted below 1e-3 and decreasing). This
    /// is why gravity is kept out of the fluid.
    #[test]
    fn a_sphere_at_rest_stays_at_rest() {
        let n = 16;
        let h = 1.0 / n as f64;
        let params = FluidParams {
            max_dt_s: 2.0 * h * h / 0.1,
            ..FluidParams::default()
        };
        let mut fl = BoxFluid::new([n; 3], h, [false; 3], 0.1, params).unwrap();
        let mut free = Immersed::new(vec![Body::free(DVec3::splat(0.5), 3.5 * h, 2.0)], 1.0);
        for _ in 0..5 {
            fl.step(fl.stable_dt(), DVec3::ZERO, &mut free).unwrap();
        }
        assert_eq!(max_abs(&fl.field.u), 0.0);
        assert_eq!(free.hydro[0].velocity, DVec3::ZERO);

        let g = DVec3::new(0.0, 0.0, -9.81);
        let mut held = Immersed::new(
            vec![Body::held(
                DVec3::new(0.5, 0.52, 0.45),
                3.5 * h,
                DVec3::ZERO,
            )],
            1.0,
        );
        let dt = fl.stable_dt();
        let mut history = Vec::new();
        for step in 0..200 {
            fl.step(dt, g, &mut held).unwrap();
            if step % 25 == 24 {
                history.push(max_abs(&fl.field.u) / (9.81 * dt));
            }
        }
        let shown: Vec<String> = history.iter().map(|v| format!("{v:.1e}")).collect();
        eprintln!("spurious currents / g Δt every 25 steps: {shown:?}");
        assert!(history.windows(2).all(|w| w[1] < w[0]), "{history:?}");
        assert!(*history.last().unwrap() < 1e-3, "{history:?}");
    }

    /// The coupled step is bit-identical on 1 and 2 threads (a free sphere
    /// pushed through a closed box for 10 steps).
    #[test]
    fn the_coupled_step_does_not_depend_on_the_thread_count() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let n = 16;
                let h = 1.0 / n as f64;
                let mut fl =
                    BoxFluid::new([n; 3], h, [false; 3], 0.05, FluidParams::default()).unwrap();
                let mut immersed =
                    Immersed::new(vec![Body::free(DVec3::splat(0.45), 3.2 * h, 1.5)], 1.0);
                immersed.external[0] = (DVec3::new(0.01, 0.0, -0.05), DVec3::ZERO);
                for _ in 0..10 {
                    let dt = fl.stable_dt().min(0.02);
                    fl.step(dt, DVec3::ZERO, &mut immersed).unwrap();
                    advance(&mut immersed, dt);
                }
                (fl.field.u.clone(), fl.p.clone(), immersed.bodies[0])
            })
        };
        let (u1, p1, b1) = run(1);
        let (u2, p2, b2) = run(2);
        assert!(u1 == u2 && p1 == p2, "the fluid differs");
        assert_eq!(b1, b2);
        assert!(b1.vel.z < 0.0);
    }
}
