//! Sphere–sphere contact forces over the Verlet list, four contacts at a time.
//!
//! A chunk of the pair list is handled in two passes: the first finds the
//! pairs that touch (|x_j − x_i| < r_i + r_j, four pairs at a time from the
//! spheres' packed (x, y, z, r) rows) and clears the others' springs and
//! outputs; the second evaluates the contacts in groups of four lanes
//! ([`F64x4`]), reading each sphere's motion as rows of a [`SphereMotion`]
//! transposed into lanes, and the last few one by one. The contact law is the same
//! generic code either way and each lane does the scalar arithmetic, so every
//! force has the bits of a one-by-one evaluation: the grouping changes the
//! speed, not the results. The lanes are 256-bit AVX registers, used on
//! x86-64 CPUs with AVX2 (checked at run time); other CPUs evaluate every
//! contact one by one.

use super::contact::{contact_force, rolling_torque, ContactForce, ContactKinematics};
use super::contact::{LaneConstants, Law, PairConstants};
#[cfg(target_arch = "x86_64")]
use super::lanes::F64x4;
use super::lanes::{Real, Row4, V3};
use super::neighbors::CHUNK;
use glam::DVec3;

/// What the force loop reads of the spheres, at the current step.
#[derive(Clone, Copy)]
pub(crate) struct SphereState<'a> {
    /// Centres and radii, (x, y, z, r).
    pub centre_radius: &'a [Row4],
    pub motion: &'a [SphereMotion],
    /// Angular velocities at mid-step, for rolling resistance.
    pub omega: &'a [DVec3],
    pub material: &'a [u16],
    /// Constants of each pair of materials, row-major.
    pub table: &'a [PairConstants],
    /// The same as [`LaneConstants::row`]s.
    pub table_rows: &'a [Row4],
    pub n_mat: usize,
    pub dt: f64,
}

/// What the contacts read of one sphere's motion, in two cache lines and in
/// rows of four, so that four spheres transpose into lanes:
/// (v, m), (v_end, r), (r ω, 0), (r ω_end, 0), with v and ω the mid-step
/// velocities (m/s, rad/s), v_end and ω_end those predicted at the end of the
/// step, m the mass (kg) and r the radius (m).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub(crate) struct SphereMotion([Row4; 4]);

impl SphereMotion {
    #[inline(always)]
    pub fn new(vel: DVec3, vel_end: DVec3, omega: DVec3, omega_end: DVec3, r: f64, m: f64) -> Self {
        SphereMotion([
            Row4::new(vel, m),
            Row4::new(vel_end, r),
            Row4::new(r * omega, 0.0),
            Row4::new(r * omega_end, 0.0),
        ])
    }
    /// Velocity predicted at the end of the step (m/s).
    #[inline(always)]
    pub fn vel_end(&self) -> DVec3 {
        DVec3::from_slice(&self.0[1].0[..3])
    }
    /// r ω_end (m/s), with ω_end the angular velocity predicted at the end of the step.
    #[inline(always)]
    pub fn r_omega_end(&self) -> DVec3 {
        DVec3::from_slice(&self.0[3].0[..3])
    }
    /// The rows as arrays.
    #[inline(always)]
    fn rows(&self) -> [[f64; 4]; 4] {
        [self.0[0].0, self.0[1].0, self.0[2].0, self.0[3].0]
    }
}

/// The motion of sphere j relative to sphere i, and their radii and masses.
#[derive(Clone, Copy)]
struct PairInputs<S> {
    /// v_i − v_j, mid-step and predicted end of step (m/s).
    dv: V3<S>,
    dv_end: V3<S>,
    /// r_i ω_i + r_j ω_j, mid-step and end of step (m/s).
    w_sum: V3<S>,
    w_sum_end: V3<S>,
    ri: S,
    rj: S,
    mi: S,
    mj: S,
}

impl<S: Real> PairInputs<S> {
    /// From the [`SphereMotion`] rows of i and j, `a[row][component]` and `b`.
    #[inline(always)]
    fn of(a: &[[S; 4]; 4], b: &[[S; 4]; 4]) -> Self {
        PairInputs {
            dv: xyz(&a[0]) - xyz(&b[0]),
            dv_end: xyz(&a[1]) - xyz(&b[1]),
            w_sum: xyz(&a[2]) + xyz(&b[2]),
            w_sum_end: xyz(&a[3]) + xyz(&b[3]),
            ri: a[1][3],
            rj: b[1][3],
            mi: a[0][3],
            mj: b[0][3],
        }
    }
}

/// The first three of a row.
#[inline(always)]
fn xyz<S: Copy>(r: &[S; 4]) -> V3<S> {
    V3 {
        x: r[0],
        y: r[1],
        z: r[2],
    }
}

impl SphereState<'_> {
    #[inline(always)]
    fn inputs(&self, i: usize, j: usize) -> PairInputs<f64> {
        PairInputs::of(&self.motion[i].rows(), &self.motion[j].rows())
    }

    #[inline(always)]
    fn material_pair(&self, i: usize, j: usize) -> usize {
        self.material[i] as usize * self.n_mat + self.material[j] as usize
    }

    #[inline(always)]
    fn constants(&self, i: usize, j: usize) -> &PairConstants {
        &self.table[self.material_pair(i, j)]
    }

    /// x_j − x_i, and whether spheres i and j overlap.
    #[inline(always)]
    fn separation(&self, i: usize, j: usize) -> (DVec3, bool) {
        let ([xi, yi, zi, ri], [xj, yj, zj, rj]) =
            (self.centre_radius[i].0, self.centre_radius[j].0);
        let rsum = ri + rj;
        let d = DVec3::new(xj - xi, yj - yi, zj - zi);
        (d, d.length_squared() < rsum * rsum)
    }
}

/// The [`SphereMotion`] rows of spheres `idx` as lanes, `[row][component]`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn motion_lanes(motion: &[SphereMotion], idx: [usize; 4]) -> [[F64x4; 4]; 4] {
    let m = [
        &motion[idx[0]].0,
        &motion[idx[1]].0,
        &motion[idx[2]].0,
        &motion[idx[3]].0,
    ];
    [
        row_lanes([&m[0][0], &m[1][0], &m[2][0], &m[3][0]]),
        row_lanes([&m[0][1], &m[1][1], &m[2][1], &m[3][1]]),
        row_lanes([&m[0][2], &m[1][2], &m[2][2], &m[3][2]]),
        row_lanes([&m[0][3], &m[1][3], &m[2][3], &m[3][3]]),
    ]
}

/// Four rows as lanes: component c of row l is lane l of the c-th result.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn row_lanes(r: [&Row4; 4]) -> [F64x4; 4] {
    F64x4::transpose([
        F64x4::load(r[0]),
        F64x4::load(r[1]),
        F64x4::load(r[2]),
        F64x4::load(r[3]),
    ])
}

/// The contact of two touching spheres (one per lane) at separation
/// d = x_j − x_i, seen from i: advances the tangential spring `shear` and
/// returns the force, the unit normal n = d/|d| and the effective radius
/// R* = r_i r_j/(r_i + r_j).
#[inline(always)]
fn contact_sphere_sphere<S: Real, L: Law>(
    law: L,
    pc: &LaneConstants<S>,
    d: V3<S>,
    g: &PairInputs<S>,
    dt: S,
    shear: &mut V3<S>,
) -> (ContactForce<S>, V3<S>, S) {
    let rsum = g.ri + g.rj;
    let dist = d.length_squared().sqrt();
    let n = d.div_by(dist);
    let k = ContactKinematics {
        n,
        delta: rsum - dist,
        r_eff: g.ri * g.rj / rsum,
        m_eff: g.mi * g.mj / (g.mi + g.mj),
        v_rel: g.dv + g.w_sum.cross(n),
        v_rel_end: g.dv_end + g.w_sum_end.cross(n),
    };
    let cf = contact_force(law, pc, &k, dt, shear);
    (cf, n, k.r_eff)
}

/// Forces of one chunk of pairs without rolling resistance: per pair the force
/// on the first sphere and n × F_t in `out` (zero for pairs apart, whose
/// springs are cleared).
pub(crate) fn pair_forces_chunk<L: Law>(
    law: L,
    st: &SphereState,
    ij: &[[u32; 2]],
    shear: &mut [DVec3],
    out: &mut [[DVec3; 2]],
) {
    debug_assert!(ij.len() <= CHUNK);
    SPLIT.with_borrow_mut(|split| {
        let avx2 = has_avx2();
        split.fill(st, ij, avx2);
        for &k in &split.apart[..split.n_apart] {
            shear[k as usize] = DVec3::ZERO;
            out[k as usize] = [DVec3::ZERO; 2];
        }
        let mut first = 0;
        if avx2 {
            // SAFETY: the CPU has AVX2, checked by `has_avx2`.
            #[cfg(target_arch = "x86_64")]
            {
                first = unsafe { contacts_by_four(law, st, ij, &split.touching, shear, out) };
            }
        }
        contacts_one_by_one(law, st, ij, &split.touching, first, shear, out);
    });
}

/// Whether the CPU evaluates four contacts at a time (x86-64 with AVX2).
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

thread_local! {
    /// Each thread's split of the chunk it works on: 14 KB, reused rather than
    /// zeroed and moved on the stack for every chunk.
    static SPLIT: std::cell::RefCell<Box<Split>> = std::cell::RefCell::new(Box::new(Split::new()));
}

/// The touching pairs of a chunk from the `first` on, one at a time.
fn contacts_one_by_one<L: Law>(
    law: L,
    st: &SphereState,
    ij: &[[u32; 2]],
    touching: &Touching,
    first: usize,
    shear: &mut [DVec3],
    out: &mut [[DVec3; 2]],
) {
    for t in first..touching.n {
        let k = touching.k[t] as usize;
        let (i, j) = (ij[k][0] as usize, ij[k][1] as usize);
        let d = V3 {
            x: touching.d[0][t],
            y: touching.d[1][t],
            z: touching.d[2][t],
        };
        let mut s = V3::from(shear[k]);
        let pc = LaneConstants::from(st.constants(i, j));
        let (cf, n, _) = contact_sphere_sphere(law, &pc, d, &st.inputs(i, j), st.dt, &mut s);
        shear[k] = s.into();
        out[k] = [cf.force.into(), n.cross(cf.tangential).into()];
    }
}

/// A chunk's pairs split into touching and apart, in chunk order, without a
/// branch per pair (which way a pair goes is unpredictable).
struct Split {
    touching: Touching,
    /// Indices in the chunk of the pairs apart.
    apart: [u16; CHUNK],
    n_apart: usize,
}

/// The touching pairs of a chunk: their indices in the chunk and x_j − x_i,
/// by component, so that four consecutive ones load as one register.
struct Touching {
    k: [u16; CHUNK],
    d: [[f64; CHUNK]; 3],
    n: usize,
}

impl Split {
    fn new() -> Self {
        Split {
            touching: Touching {
                k: [0; CHUNK],
                d: [[0.0; CHUNK]; 3],
                n: 0,
            },
            apart: [0; CHUNK],
            n_apart: 0,
        }
    }

    /// Splits the pairs `ij` of a chunk, four at a time where `avx2` says
    /// the CPU can.
    #[inline(always)]
    fn fill(&mut self, st: &SphereState, ij: &[[u32; 2]], avx2: bool) {
        (self.touching.n, self.n_apart) = (0, 0);
        let mut first = 0;
        if avx2 {
            // SAFETY: the caller checked that the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            {
                first = unsafe { split_by_four(st.centre_radius, ij, self) };
            }
        }
        // The counts stay in registers: stored through `self` on every pair,
        // they would be reloaded (and stall) on the next.
        let (mut n, mut n_apart) = (self.touching.n, self.n_apart);
        let (t, apart) = (&mut self.touching, &mut self.apart);
        for (k, &[i, j]) in ij.iter().enumerate().skip(first) {
            let (d, touching) = st.separation(i as usize, j as usize);
            t.k[n] = k as u16;
            t.d[0][n] = d.x;
            t.d[1][n] = d.y;
            t.d[2][n] = d.z;
            apart[n_apart] = k as u16;
            n += touching as usize;
            n_apart += !touching as usize;
        }
        (t.n, self.n_apart) = (n, n_apart);
    }
}

/// Splits the first pairs of `ij` four at a time into `split` (empty), as
/// [`Split::fill`] does one at a time; returns how many it split (a remainder
/// of fewer than four is left to the caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn split_by_four(centre_radius: &[Row4], ij: &[[u32; 2]], split: &mut Split) -> usize {
    let n_by_four = ij.len() / 4 * 4;
    let (mut n, mut n_apart) = (0, 0);
    let t = &mut split.touching;
    for k in (0..n_by_four).step_by(4) {
        let rows = [
            separation_and_sum(centre_radius, ij[k]),
            separation_and_sum(centre_radius, ij[k + 1]),
            separation_and_sum(centre_radius, ij[k + 2]),
            separation_and_sum(centre_radius, ij[k + 3]),
        ];
        let [x, y, z, rsum] = F64x4::transpose(rows);
        let bits = F64x4::bits((rsum * rsum).gt(V3 { x, y, z }.length_squared()));
        x.store_selected(bits, &mut t.d[0][n..]);
        y.store_selected(bits, &mut t.d[1][n..]);
        z.store_selected(bits, &mut t.d[2][n..]);
        for l in 0..4 {
            let touching = (bits >> l) & 1;
            t.k[n] = (k + l) as u16;
            split.apart[n_apart] = (k + l) as u16;
            n += touching as usize;
            n_apart += (touching ^ 1) as usize;
        }
    }
    (t.n, split.n_apart) = (n, n_apart);
    n_by_four
}

/// x_j − x_i and r_i + r_j of pair [i, j], as lanes x, y, z, r.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn separation_and_sum(centre_radius: &[Row4], [i, j]: [u32; 2]) -> F64x4 {
    let (a, b) = (
        F64x4::load(&centre_radius[i as usize]),
        F64x4::load(&centre_radius[j as usize]),
    );
    (b - a).with_last_of(a + b)
}

/// The first `n` contacts of `touching` four at a time, in AVX registers;
/// returns how many it evaluated (a remainder of fewer than four is left to
/// the caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn contacts_by_four<L: Law>(
    law: L,
    st: &SphereState,
    ij: &[[u32; 2]],
    touching: &Touching,
    shear: &mut [DVec3],
    out: &mut [[DVec3; 2]],
) -> usize {
    let n_by_four = touching.n / 4 * 4;
    let dt = F64x4::splat(st.dt);
    // No closures here: they would not inherit the target feature and stay calls.
    for t in (0..n_by_four).step_by(4) {
        let k = [
            touching.k[t] as usize,
            touching.k[t + 1] as usize,
            touching.k[t + 2] as usize,
            touching.k[t + 3] as usize,
        ];
        let [i0, j0] = ij[k[0]];
        let [i1, j1] = ij[k[1]];
        let [i2, j2] = ij[k[2]];
        let [i3, j3] = ij[k[3]];
        let (i, j) = (
            [i0 as usize, i1 as usize, i2 as usize, i3 as usize],
            [j0 as usize, j1 as usize, j2 as usize, j3 as usize],
        );
        let g = PairInputs::of(&motion_lanes(st.motion, i), &motion_lanes(st.motion, j));
        let [dx, dy, dz] = &touching.d;
        let d = V3 {
            x: F64x4::from_array([dx[t], dx[t + 1], dx[t + 2], dx[t + 3]]),
            y: F64x4::from_array([dy[t], dy[t + 1], dy[t + 2], dy[t + 3]]),
            z: F64x4::from_array([dz[t], dz[t + 1], dz[t + 2], dz[t + 3]]),
        };
        let [e_star, g_star, friction, damping] = row_lanes([
            &st.table_rows[st.material_pair(i[0], j[0])],
            &st.table_rows[st.material_pair(i[1], j[1])],
            &st.table_rows[st.material_pair(i[2], j[2])],
            &st.table_rows[st.material_pair(i[3], j[3])],
        ]);
        let pc = LaneConstants {
            e_star,
            g_star,
            friction,
            damping,
        };
        let mut s = V3::gather([shear[k[0]], shear[k[1]], shear[k[2]], shear[k[3]]]);
        let (cf, n, _) = contact_sphere_sphere(law, &pc, d, &g, dt, &mut s);
        let (s, force, arm) = (s.lanes(), cf.force.lanes(), n.cross(cf.tangential).lanes());
        for l in 0..4 {
            shear[k[l]] = s[l];
            out[k[l]] = [force[l], arm[l]];
        }
    }
    n_by_four
}

/// Forces of one chunk of pairs with rolling resistance, one contact at a
/// time: as [`pair_forces_chunk`], and the rolling torque on the first sphere
/// in `roll_out` (its history in `roll`).
pub(crate) fn pair_forces_chunk_rolling<L: Law>(
    law: L,
    st: &SphereState,
    ij: &[[u32; 2]],
    (shear, roll): (&mut [DVec3], &mut [DVec3]),
    (out, roll_out): (&mut [[DVec3; 2]], &mut [DVec3]),
) {
    for (k, &[i, j]) in ij.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let (d, touching) = st.separation(i, j);
        if !touching {
            (shear[k], roll[k]) = (DVec3::ZERO, DVec3::ZERO);
            (out[k], roll_out[k]) = ([DVec3::ZERO; 2], DVec3::ZERO);
            continue;
        }
        let pc = st.constants(i, j);
        let mut s = V3::from(shear[k]);
        let (cf, n, r_eff) =
            contact_sphere_sphere(law, &pc.into(), d.into(), &st.inputs(i, j), st.dt, &mut s);
        shear[k] = s.into();
        let n = DVec3::from(n);
        let w_rel = st.omega[i] - st.omega[j];
        roll_out[k] = rolling_torque(pc, n, r_eff, cf.kn, cf.normal, w_rel, st.dt, &mut roll[k]);
        out[k] = [cf.force.into(), n.cross(cf.tangential.into())];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::{ContactModel, Hertz, Linear};
    use crate::material::Solid;
    use crate::rng::Rng;

    /// The springs and the per-pair outputs of a chunk.
    type Outputs = (Vec<DVec3>, Vec<[DVec3; 2]>);

    /// A chunk of random pairs between spheres of two materials: about two
    /// thirds overlapping, with random velocities, spins and springs (zero,
    /// small, and large enough to slide).
    struct Case {
        pos: Vec<DVec3>,
        centre_radius: Vec<Row4>,
        vel: Vec<DVec3>,
        omega: Vec<DVec3>,
        vel_end: Vec<DVec3>,
        omega_end: Vec<DVec3>,
        radius: Vec<f64>,
        mass: Vec<f64>,
        material: Vec<u16>,
        motion: Vec<SphereMotion>,
        table: Vec<PairConstants>,
        table_rows: Vec<Row4>,
        ij: Vec<[u32; 2]>,
        shear: Vec<DVec3>,
    }

    impl Case {
        fn new(seed: u64, n_pairs: usize) -> Self {
            let mut rng = Rng::new(seed, 0);
            let mut v = |s: f64| DVec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s));
            let n = 2 * n_pairs;
            let mut c = Case {
                pos: Vec::new(),
                centre_radius: Vec::new(),
                vel: (0..n).map(|_| v(0.1)).collect(),
                omega: (0..n).map(|_| v(50.0)).collect(),
                vel_end: (0..n).map(|_| v(0.1)).collect(),
                omega_end: (0..n).map(|_| v(50.0)).collect(),
                radius: Vec::new(),
                mass: Vec::new(),
                material: Vec::new(),
                motion: Vec::new(),
                table: Vec::new(),
                table_rows: Vec::new(),
                ij: (0..n_pairs as u32).map(|k| [2 * k, 2 * k + 1]).collect(),
                shear: Vec::new(),
            };
            let mut rng = Rng::new(seed, 1);
            for k in 0..n_pairs {
                let (ri, rj) = (rng.range(0.5e-3, 1e-3), rng.range(0.5e-3, 1e-3));
                let dir = DVec3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                )
                .normalize();
                // Gap from −2 % (overlap) to +1 % of the radii's sum.
                let dist = (ri + rj) * (1.0 + rng.range(-0.02, 0.01));
                let x = DVec3::new(k as f64 * 1e-2, 0.0, 0.0);
                c.pos.extend([x, x + dist * dir]);
                c.radius.extend([ri, rj]);
                c.mass
                    .extend([2500.0 * ri.powi(3) * 4.19, 2500.0 * rj.powi(3) * 4.19]);
                c.material
                    .extend([rng.below(2) as u16, rng.below(2) as u16]);
                let s = match k % 3 {
                    0 => DVec3::ZERO,
                    1 => 1e-7 * DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()),
                    _ => 1e-4 * DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()),
                };
                c.shear.push(s);
            }
            c.centre_radius = (c.pos.iter().zip(&c.radius))
                .map(|(&x, &r)| Row4::new(x, r))
                .collect();
            let mut soft = Solid::glass();
            soft.youngs_modulus_pa = 1e7;
            soft.friction = 0.3;
            let solids = [Solid::glass(), soft];
            for a in &solids {
                for b in &solids {
                    c.table.push(PairConstants::particle_particle(
                        a,
                        b,
                        &ContactModel::HertzMindlin,
                    ));
                }
            }
            c.table_rows = c.table.iter().map(LaneConstants::row).collect();
            c.motion = (0..n)
                .map(|i| {
                    let (v, w) = ((c.vel[i], c.vel_end[i]), (c.omega[i], c.omega_end[i]));
                    SphereMotion::new(v.0, v.1, w.0, w.1, c.radius[i], c.mass[i])
                })
                .collect();
            c
        }

        fn state(&self) -> SphereState<'_> {
            SphereState {
                centre_radius: &self.centre_radius,
                motion: &self.motion,
                omega: &self.omega,
                material: &self.material,
                table: &self.table,
                table_rows: &self.table_rows,
                n_mat: 2,
                dt: 5e-6,
            }
        }

        /// The relative motion of pair (i, j) computed as glam does from the
        /// unpacked fields.
        fn inputs(&self, i: usize, j: usize) -> PairInputs<f64> {
            let (ri, rj) = (self.radius[i], self.radius[j]);
            PairInputs {
                dv: (self.vel[i] - self.vel[j]).into(),
                dv_end: (self.vel_end[i] - self.vel_end[j]).into(),
                w_sum: (ri * self.omega[i] + rj * self.omega[j]).into(),
                w_sum_end: (ri * self.omega_end[i] + rj * self.omega_end[j]).into(),
                ri,
                rj,
                mi: self.mass[i],
                mj: self.mass[j],
            }
        }

        /// x_j − x_i and whether the pair touches, as glam does from the
        /// unpacked fields.
        fn separation(&self, i: usize, j: usize) -> (DVec3, bool) {
            let rsum = self.radius[i] + self.radius[j];
            let d = self.pos[j] - self.pos[i];
            (d, d.length_squared() < rsum * rsum)
        }

        /// Springs and outputs of `pair_forces_chunk`, and of the scalar
        /// contact law applied to each pair on its own; the number of contacts
        /// in gross sliding (|F_t| = μ F_n).
        fn both<L: Law>(&self, law: L) -> ([Outputs; 2], usize) {
            let st = self.state();
            let mut shear = self.shear.clone();
            let mut out = vec![[DVec3::splat(7.0); 2]; self.ij.len()];
            pair_forces_chunk(law, &st, &self.ij, &mut shear, &mut out);
            let mut shear_1 = self.shear.clone();
            let mut out_1 = vec![[DVec3::ZERO; 2]; self.ij.len()];
            let mut sliding = 0;
            for (k, &[i, j]) in self.ij.iter().enumerate() {
                let (i, j) = (i as usize, j as usize);
                let (d, touching) = self.separation(i, j);
                if !touching {
                    shear_1[k] = DVec3::ZERO;
                    continue;
                }
                let mut s = V3::from(shear_1[k]);
                let pc = LaneConstants::from(st.constants(i, j));
                let (cf, n, _) =
                    contact_sphere_sphere(law, &pc, d.into(), &self.inputs(i, j), st.dt, &mut s);
                shear_1[k] = s.into();
                out_1[k] = [cf.force.into(), n.cross(cf.tangential).into()];
                let limit = pc.friction * cf.normal;
                sliding += ((cf.tangential.length_squared().sqrt() - limit).abs() < 1e-12 * limit)
                    as usize;
            }
            ([(shear, out), (shear_1, out_1)], sliding)
        }
    }

    /// The grouped evaluation (four lanes in AVX registers where the CPU has
    /// AVX2, the scalar law for the rest) gives every force and spring bit for
    /// bit as the scalar law one pair at a time, for Hertz–Mindlin and the
    /// linear law, sticking and sliding contacts, zero and non-zero history,
    /// two materials. Exact equality: the lanes do the same IEEE operations.
    #[test]
    fn four_lanes_give_the_bits_of_one_contact_at_a_time() {
        #[cfg(target_arch = "x86_64")]
        assert!(
            std::arch::is_x86_feature_detected!("avx2"),
            "this test checks the AVX2 lanes; the CPU has none"
        );
        let case = Case::new(17, CHUNK - 3);
        let touching = case
            .ij
            .iter()
            .filter(|&&[i, j]| case.separation(i as usize, j as usize).1)
            .count();
        assert!(
            touching > CHUNK / 2 && touching < CHUNK,
            "{touching} touching"
        );
        for (law, ([(shear, out), (shear_1, out_1)], sliding)) in [
            ("Hertz", case.both(Hertz)),
            ("linear", case.both(Linear { kn: 1e4, kt: 3e3 })),
        ] {
            assert!(
                sliding > 20 && sliding < touching - 20,
                "{law}: {sliding} of {touching} contacts slide"
            );
            assert_eq!(shear, shear_1, "{law}");
            assert_eq!(out, out_1, "{law}");
        }
    }
}
