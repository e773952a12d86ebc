//! The ground truth of each 1 kHz sample: the state the sensors measure, as a CSV row
//! (`--truth`) and as the frames of `dbc/truth.dbc` (`--truth-iface`).

/// Ground truth of one 1 kHz sample (SI units; entries `≥ n` zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthSample {
    /// Sample time (s since start).
    pub t_s: f64,
    /// Number of joints.
    pub joints: usize,
    /// Link angles (rad).
    pub q: [f64; 3],
    /// Link velocities (rad/s).
    pub dq: [f64; 3],
    /// Link accelerations (rad/s²).
    pub ddq: [f64; 3],
    /// Elastic joint torque (N·m).
    pub tau: [f64; 3],
    /// External joint torque (N·m).
    pub tau_ext: [f64; 3],
    /// External force at the end effector (N).
    pub force_n: [f64; 2],
    /// Load mass (kg).
    pub mass_kg: f64,
    /// The sample counter carried by this sample's sensor frames.
    pub counter: u8,
}

impl TruthSample {
    /// The truth CSV header for `n` joints:
    /// `t,q1..qn,dq1..dqn,ddq1..ddqn,tau1..taun,tau_ext1..tau_extn,fx,fy,mass`.
    pub fn csv_header(n: usize) -> String {
        let mut h = String::from("t");
        for name in ["q", "dq", "ddq", "tau", "tau_ext"] {
            for i in 1..=n {
                h.push_str(&format!(",{name}{i}"));
            }
        }
        h.push_str(",fx,fy,mass");
        h
    }
    /// One CSV row (full precision: shortest round-trip representation of each f64).
    pub fn write_csv_row<W: std::io::Write>(&self, out: &mut W) -> std::io::Result<()> {
        write!(out, "{}", self.t_s)?;
        let n = self.joints;
        for v in [&self.q, &self.dq, &self.ddq, &self.tau, &self.tau_ext] {
            for x in &v[..n] {
                write!(out, ",{x}")?;
            }
        }
        writeln!(
            out,
            ",{},{},{}",
            self.force_n[0], self.force_n[1], self.mass_kg
        )
    }
}

#[cfg(test)]
mod tests {
    use super::TruthSample;

    #[test]
    fn truth_csv_header() {
        assert_eq!(
            TruthSample::csv_header(3),
            "t,q1,q2,q3,dq1,dq2,dq3,ddq1,ddq2,ddq3,tau1,tau2,tau3,tau_ext1,tau_ext2,tau_ext3,fx,fy,mass"
        );
        assert_eq!(
            TruthSample::csv_header(1),
            "t,q1,dq1,ddq1,tau1,tau_ext1,fx,fy,mass"
        );
    }
}
