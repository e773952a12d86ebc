//! The model workspace ([`ModelData`]) against the per-term functions as they were written
//! before it, one trigonometric evaluation per use, kept here verbatim as the reference: the
//! workspace must give the same values bit for bit on random states of the 3-link robot, the
//! 2-link arm (with and without payload) and the single joint.

use super::*;
use rand::{RngExt, SeedableRng};

fn u(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}
fn u_perp(theta: f64) -> Vector2<f64> {
    Vector2::new(-theta.sin(), theta.cos())
}

/// The per-term functions, each from `q` alone.
struct Reference<'a>(&'a ChainModel);

impl Reference<'_> {
    fn thetas(&self, q: &JointVector) -> [f64; MAX_JOINTS] {
        let mut th = [0.0; MAX_JOINTS];
        let mut acc = 0.0;
        for i in 0..self.0.n {
            acc += q[i];
            th[i] = acc;
        }
        th
    }
    fn point_jacobian(&self, th: &[f64; MAX_JOINTS], i: usize, c: f64) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        for k in 0..=i {
            let mut col = c * u_perp(th[i]);
            for j in k..i {
                col += self.0.links[j].length_m * u_perp(th[j]);
            }
            jac.set_column(k, &col);
        }
        jac
    }
    fn point_jacobian_dq(
        &self,
        th: &[f64; MAX_JOINTS],
        i: usize,
        c: f64,
        r: usize,
    ) -> Matrix2x3<f64> {
        let mut d = Matrix2x3::zeros();
        if r > i {
            return d;
        }
        for k in 0..=i {
            let mut col = -c * u(th[i]);
            for j in k.max(r)..i {
                col -= self.0.links[j].length_m * u(th[j]);
            }
            d.set_column(k, &col);
        }
        d
    }
    fn mass_matrix(&self, q: &JointVector) -> JointMatrix {
        let m0 = self.0;
        let th = self.thetas(q);
        let mut m = JointMatrix::zeros();
        for i in 0..m0.n {
            let l = &m0.links[i];
            let jv = self.point_jacobian(&th, i, l.com_m);
            m += l.mass_kg * jv.transpose() * jv;
            for a in 0..=i {
                for b in 0..=i {
                    m[(a, b)] += l.inertia_kgm2;
                }
            }
        }
        if m0.payload_kg > 0.0 {
            let je = self.point_jacobian(&th, m0.n - 1, m0.links[m0.n - 1].length_m);
            m += m0.payload_kg * je.transpose() * je;
        }
        for k in m0.n..MAX_JOINTS {
            m[(k, k)] = 1.0;
        }
        m
    }
    fn mass_matrix_dq(&self, th: &[f64; MAX_JOINTS], r: usize) -> JointMatrix {
        let m0 = self.0;
        let mut d = JointMatrix::zeros();
        let mut add = |mass: f64, i: usize, c: f64| {
            let jv = self.point_jacobian(th, i, c);
            let dj = self.point_jacobian_dq(th, i, c, r);
            let t = dj.transpose() * jv;
            d += mass * (t + t.transpose());
        };
        for i in 0..m0.n {
            add(m0.links[i].mass_kg, i, m0.links[i].com_m);
        }
        if m0.payload_kg > 0.0 {
            add(m0.payload_kg, m0.n - 1, m0.links[m0.n - 1].length_m);
        }
        d
    }
    fn mass_matrix_dot(&self, q: &JointVector, dq: &JointVector) -> JointMatrix {
        let th = self.thetas(q);
        let mut md = JointMatrix::zeros();
        for r in 0..self.0.n {
            md += self.mass_matrix_dq(&th, r) * dq[r];
        }
        md
    }
    fn coriolis(&self, q: &JointVector, dq: &JointVector) -> JointMatrix {
        let n = self.0.n;
        let th = self.thetas(q);
        let mut dm = [JointMatrix::zeros(); MAX_JOINTS];
        for (r, d) in dm.iter_mut().enumerate().take(n) {
            *d = self.mass_matrix_dq(&th, r);
        }
        let mut c = JointMatrix::zeros();
        for k in 0..n {
            for j in 0..n {
                let mut s = 0.0;
                for r in 0..n {
                    s += 0.5 * (dm[r][(k, j)] + dm[j][(k, r)] - dm[k][(r, j)]) * dq[r];
                }
                c[(k, j)] = s;
            }
        }
        c
    }
    fn gravity_torque(&self, q: &JointVector) -> JointVector {
        let m0 = self.0;
        let th = self.thetas(q);
        let mut g = JointVector::zeros();
        for i in 0..m0.n {
            let jv = self.point_jacobian(&th, i, m0.links[i].com_m);
            g -= m0.links[i].mass_kg * jv.transpose() * m0.gravity;
        }
        if m0.payload_kg > 0.0 {
            let je = self.point_jacobian(&th, m0.n - 1, m0.links[m0.n - 1].length_m);
            g -= m0.payload_kg * je.transpose() * m0.gravity;
        }
        g
    }
    fn jacobian(&self, q: &JointVector) -> Matrix2x3<f64> {
        let th = self.thetas(q);
        let n = self.0.n;
        self.point_jacobian(&th, n - 1, self.0.links[n - 1].length_m)
    }
    fn jacobian_dot(&self, q: &JointVector, dq: &JointVector) -> Matrix2x3<f64> {
        let th = self.thetas(q);
        let i = self.0.n - 1;
        let c = self.0.links[i].length_m;
        let mut jd = Matrix2x3::zeros();
        for r in 0..self.0.n {
            jd += self.point_jacobian_dq(&th, i, c, r) * dq[r];
        }
        jd
    }
    fn end_effector(&self, q: &JointVector) -> [f64; 2] {
        let th = self.thetas(q);
        let mut p = Vector2::zeros();
        for i in 0..self.0.n {
            p += self.0.links[i].length_m * u(th[i]);
        }
        [p.x, p.y]
    }
}

fn models() -> [ChainModel; 6] {
    [
        ChainModel::single_joint_sec4(),
        ChainModel::rehab_3link(),
        ChainModel::rehab_3link().with_payload_kg(3.0),
        ChainModel::arm_2link_paper2(),
        ChainModel::arm_2link_paper2().with_payload_kg(25.0),
        ChainModel::rehab_3link().scaled_inertia(1.3),
    ]
}

fn random(rng: &mut rand_chacha::ChaCha8Rng, n: usize, r: f64) -> JointVector {
    let mut v = JointVector::zeros();
    for i in 0..n {
        v[i] = rng.random_range(-r..r);
    }
    v
}

#[test]
fn model_data_equals_the_per_term_functions_bit_for_bit() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    for model in models() {
        let r = Reference(&model);
        for _ in 0..300 {
            let n = model.joints();
            let (q, dq, dq2) = (
                random(&mut rng, n, 4.0),
                random(&mut rng, n, 6.0),
                random(&mut rng, n, 6.0),
            );
            let d = model.data(&q);
            assert_eq!(*d.mass_matrix(), r.mass_matrix(&q));
            assert_eq!(*d.gravity_torque(), r.gravity_torque(&q));
            assert_eq!(*d.jacobian(), r.jacobian(&q));
            assert_eq!(d.end_effector(), r.end_effector(&q));
            // One evaluation serves any velocity.
            for v in [dq, dq2] {
                assert_eq!(d.coriolis(&v), r.coriolis(&q, &v));
                assert_eq!(d.mass_matrix_dot(&v), r.mass_matrix_dot(&q, &v));
                assert_eq!(d.jacobian_dot(&v), r.jacobian_dot(&q, &v));
            }
            // The model's own per-term functions, now built on the workspace.
            assert_eq!(model.mass_matrix(&q), r.mass_matrix(&q));
            assert_eq!(model.coriolis(&q, &dq), r.coriolis(&q, &dq));
            assert_eq!(model.gravity_torque(&q), r.gravity_torque(&q));
            assert_eq!(model.jacobian(&q), r.jacobian(&q));
            assert_eq!(model.jacobian_dot(&q, &dq), r.jacobian_dot(&q, &dq));
            assert_eq!(model.mass_matrix_dot(&q, &dq), r.mass_matrix_dot(&q, &dq));
            assert_eq!(model.end_effector(&q), r.end_effector(&q));
        }
    }
}

#[test]
fn frames_are_shared_by_models_of_the_same_lengths() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let robot = ChainModel::rehab_3link();
    let loaded = robot.with_payload_kg(2.5).scaled_inertia(0.8);
    assert!(robot.same_kinematics(&loaded));
    assert!(!robot.same_kinematics(&ChainModel::arm_2link_paper2()));
    for _ in 0..50 {
        let q = random(&mut rng, 3, 4.0);
        let d = robot.data(&q);
        assert_eq!(loaded.data_with_frames(*d.frames()), loaded.data(&q));
    }
}

#[test]
fn regressor_shares_the_kinematics_of_the_workspace() {
    // Y π from the workspace's frames equals M q̈ + C q̇ + g + τ_f from the same workspace.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    for model in models() {
        let p = model.dynamic_parameters();
        for _ in 0..100 {
            let n = model.joints();
            let (q, dq, ddq) = (
                random(&mut rng, n, 4.0),
                random(&mut rng, n, 6.0),
                random(&mut rng, n, 20.0),
            );
            let d = model.data(&q);
            let mut want = d.mass_matrix() * ddq
                + d.coriolis(&dq) * dq
                + d.gravity_torque()
                + model.friction_torque(&dq);
            for k in n..MAX_JOINTS {
                want[k] = 0.0;
            }
            let got = model.regressor_with_frames(d.frames(), &dq, &ddq) * p;
            assert!((got - want).abs().max() < 1e-11 * (1.0 + want.abs().max()));
        }
    }
}
