use hodo_gateway::observer::{hodo::*, sosml::*};
use hodo_gateway::model::*;
use rand::SeedableRng;
use rand_distr_free::*;
mod rand_distr_free {
    use rand::RngExt;
    pub fn gauss(r: &mut rand_chacha::ChaCha8Rng) -> f64 {
        let u1: f64 = r.random_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = r.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

const SOS: [[f64; 6]; 3] = [
    [5.9795780370003229e-05, 1.1959156074000646e-04, 5.9795780370003229e-05, 1.0, -0.72654252800536101, 0.0],
    [1.0, 2.0, 1.0, 1.0, -1.5216904260722459, 0.60000000000000009],
    [1.0, 1.0, 0.0, 1.0, -1.7363101655347295, 0.82566454862066063],
];
#[derive(Default, Clone, Copy)]
struct Bw { z: [[f64; 2]; 3] }
impl Bw { fn step(&mut self, mut x: f64) -> f64 { for (s, z) in SOS.iter().zip(self.z.iter_mut()) { let y = s[0]*x + z[0]; z[0] = s[1]*x - s[4]*y + z[1]; z[1] = s[2]*x - s[5]*y; x = y; } x } }
fn run(kh: [f64;6], ks: [f64;4], dist_amp: f64, gauss_sd: f64, quantum: f64, fc: f64) -> (f64, f64, f64, f64) {
    let m = ChainModel::single_joint_sec4();
    let f = |q: f64| { let qv = JointVector::new(q,0.,0.); -m.gravity_torque(&qv)[0] / 5.0 };
    let w = |t: f64| dist_amp * (std::f64::consts::TAU * (6.0 * t + t * t / 8.0)).sin();
    let h = 1e-3;
    let hp = HodoParams::new(kh, h).unwrap();
    let sp = SosmlParams::new(ks, h).unwrap();
    let mut hs = HodoState::new(0.0);
    let mut ss = SosmlState::new(0.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut q, mut dq) = (0.0f64, 0.0f64);
    let meas = |q: f64, rng: &mut rand_chacha::ChaCha8Rng| { let x = q + gauss_sd * gauss(rng); if quantum > 0.0 { (x / quantum).round() * quantum } else { x } };
    let mut qm_prev = meas(q, &mut rng); let mut vf = 0.0; let mut b = [Bw::default(); 6];
    let (mut eh, mut es, mut nh, mut ns, mut cnt) = (0.0, 0.0, 0.0, 0.0, 0);
    let sub = 10; let hh = h / sub as f64;
    for k in 1..8000 {
        for j in 0..sub {
            let t = (k - 1) as f64 * h + j as f64 * hh;
            let a = |t: f64, q: f64| f(q) + w(t);
            let k1q = dq; let k1v = a(t, q);
            let k2q = dq + 0.5*hh*k1v; let k2v = a(t+0.5*hh, q+0.5*hh*k1q);
            let k3q = dq + 0.5*hh*k2v; let k3v = a(t+0.5*hh, q+0.5*hh*k2q);
            let k4q = dq + hh*k3v; let k4v = a(t+hh, q+hh*k3q);
            q += hh/6.0*(k1q+2.0*k2q+2.0*k3q+k4q); dq += hh/6.0*(k1v+2.0*k2v+2.0*k3v+k4v);
        }
        let t = k as f64 * h;
        let qm = meas(q, &mut rng);
        let v0 = (qm - qm_prev) / h; qm_prev = qm; let al = if fc > 0.0 { 1.0 - (-std::f64::consts::TAU*fc*h).exp() } else { 1.0 }; vf += al * (v0 - vf); let v = vf;
        let fq = f(qm);
        let oh = hs.step(&hp, v, fq);
        let os = ss.step(&sp, v, fq);
        let (dh, ds, wt, ah, as_, tr) = (b[0].step(oh.disturbance_rad_s2), b[1].step(os.disturbance_rad_s2), b[2].step(w(t)), b[3].step(oh.accel_rad_s2), b[4].step(os.accel_rad_s2), b[5].step(fq + w(t)));
        if t > 1.0 { cnt += 1; eh += (dh - wt).powi(2); es += (ds - wt).powi(2);
          nh += (ah - tr).powi(2); ns += (as_ - tr).powi(2); }
    }
    let c = cnt as f64;
    ((eh/c).sqrt(), (es/c).sqrt(), (nh/c).sqrt(), (ns/c).sqrt())
}

#[test]
fn tune() {
    let qu = std::f64::consts::TAU / 262144.0;
    let kh = [1.0, 900.0, 5.0, 7e4, 50.0, 0.45 * 900.0 * 7e4];
    for &k4s in &[7e4f64, 8e4, 9e4, 1e5, 1.2e5] {
        let ks = [1.0, 900.0, 5.0, k4s];
        let (eh, es, _, _) = run(kh, ks, 2.0, 0.0, qu, 0.0); let (_, _, nh, ns) = run(kh, ks, 0.0, 2.618e-5*0.5f64.sqrt(), qu, 0.0);
        let (_, _, qh, qs) = run(kh, ks, 0.5, 0.0, qu, 0.0);
        println!("k4s {k4s}: dist rms hodo {eh:.4} sosml {es:.4} ratio {:.2} | acc err gauss h {nh:.3} s {ns:.3} | quant small-dist acc err h {qh:.3} s {qs:.3}", es/eh);
    }
}
