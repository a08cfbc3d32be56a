//! The calibration a run's filters estimated, as `metrics.json` and the console report it
//! (`tagnav sim`, `tagnav localize`): per method, each parameter its filter estimates
//! (`tagnav_estimation::ekf::Calibration`) with its standard deviation and, in a simulated
//! run, the simulator's true value beside it.
//!
//! Conventions (the filter's states): the wheel scales and the separation scale are
//! `true / nominal - 1` (a wheel whose radius is 1 % larger than the robot description
//! says has `+0.01`); the time offset is the camera's stamp minus the frame's true time
//! (s, a camera that stamps late has a positive offset); the mount yaw is the camera's turn
//! about its own vertical axis from the nominal mount (rad, counter-clockwise seen from
//! above).

use serde::{Deserialize, Serialize};
use tagnav_estimation::ekf::{Calibration, Estimate};

/// One estimated parameter, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParameterReport {
    /// The estimate at the end of the run.
    pub value: f64,
    /// Its standard deviation.
    pub sigma: f64,
    /// The simulator's true value (absent for a recording).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<f64>,
}

/// The true calibration of a simulated robot, against the nominal one it is told (the
/// module docs' conventions); a field the simulator does not know is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CalibrationTruth {
    /// Left wheel: true travel / measured travel - 1.
    pub wheel_scale_left: Option<f64>,
    /// Right wheel: true travel / measured travel - 1.
    pub wheel_scale_right: Option<f64>,
    /// True wheel separation / nominal - 1.
    pub separation_scale: Option<f64>,
    /// Camera stamp - true time (s).
    pub time_offset_s: Option<f64>,
    /// The camera's true yaw about its own vertical axis from the nominal mount (rad).
    pub mount_yaw_rad: Option<f64>,
}

/// The true calibration of the simulator's robot against the nominal one the estimator is
/// told (`Simulator::calibration_truth`, in the filter's conventions).
pub fn sim_truth(sim: &tagnav_sim::Simulator) -> CalibrationTruth {
    let c = sim.calibration_truth();
    CalibrationTruth {
        wheel_scale_left: Some(c.wheel_travel_scale[0] - 1.0),
        wheel_scale_right: Some(c.wheel_travel_scale[1] - 1.0),
        separation_scale: Some(c.wheel_separation_scale - 1.0),
        time_offset_s: Some(c.camera_time_offset_s),
        mount_yaw_rad: Some(c.mount_yaw_rad),
    }
}

/// What one method's filter estimated; a parameter it does not estimate is absent.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CalibrationReport {
    /// Left wheel's scale error (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_scale_left: Option<ParameterReport>,
    /// Right wheel's scale error (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_scale_right: Option<ParameterReport>,
    /// Wheel separation's scale error (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub separation_scale: Option<ParameterReport>,
    /// Camera-odometry time offset (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_offset_s: Option<ParameterReport>,
    /// Camera mount's yaw error (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount_yaw_rad: Option<ParameterReport>,
}

impl CalibrationReport {
    /// The filter's calibration with the true values beside it; `None` when the filter
    /// estimates nothing.
    pub fn new(c: &Calibration, truth: &CalibrationTruth) -> Option<CalibrationReport> {
        let p = |e: Option<Estimate>, t: Option<f64>| {
            e.map(|e| ParameterReport {
                value: e.value,
                sigma: e.sigma,
                truth: t,
            })
        };
        let r = CalibrationReport {
            wheel_scale_left: p(c.wheel_scale_left, truth.wheel_scale_left),
            wheel_scale_right: p(c.wheel_scale_right, truth.wheel_scale_right),
            separation_scale: p(c.separation_scale, truth.separation_scale),
            time_offset_s: p(c.time_offset_s, truth.time_offset_s),
            mount_yaw_rad: p(c.mount_yaw_rad, truth.mount_yaw_rad),
        };
        (r != CalibrationReport::default()).then_some(r)
    }

    /// The parameters with their names, display units and the factor from SI to them.
    pub fn rows(&self) -> [(&'static str, &'static str, f64, Option<ParameterReport>); 5] {
        [
            ("wheel scale left", "%", 100.0, self.wheel_scale_left),
            ("wheel scale right", "%", 100.0, self.wheel_scale_right),
            ("separation scale", "%", 100.0, self.separation_scale),
            ("camera time offset", "ms", 1000.0, self.time_offset_s),
            (
                "camera mount yaw",
                "deg",
                180.0 / std::f64::consts::PI,
                self.mount_yaw_rad,
            ),
        ]
    }
}

/// The console table of the calibration each method estimated (empty when none did).
pub fn calibration_table<'a>(
    reports: impl IntoIterator<Item = (&'a String, &'a CalibrationReport)>,
) -> String {
    let mut s = String::new();
    for (method, r) in reports {
        if s.is_empty() {
            s.push_str(&format!(
                "{:<18} {:<20} {:>10} {:>9} {:>10} {:>8}\n",
                "calibration", "parameter", "estimate", "2-sigma", "truth", "unit"
            ));
        }
        for (name, unit, k, p) in r.rows() {
            let Some(p) = p else { continue };
            let truth = p
                .truth
                .map_or("-".to_string(), |t| format!("{:+.3}", k * t));
            s.push_str(&format!(
                "{:<18} {:<20} {:>+10.3} {:>9.3} {:>10} {:>8}\n",
                method,
                name,
                k * p.value,
                2.0 * k * p.sigma,
                truth,
                unit
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_keeps_what_is_estimated_and_the_table_shows_units() {
        let e = |v: f64| {
            Some(Estimate {
                value: v,
                sigma: 0.1 * v.abs(),
            })
        };
        let c = Calibration {
            wheel_scale_left: e(0.004),
            wheel_scale_right: e(-0.002),
            separation_scale: None,
            time_offset_s: e(0.03),
            mount_yaw_rad: None,
            correlation: [[0.0; 5]; 5],
        };
        let truth = CalibrationTruth {
            time_offset_s: Some(0.031),
            ..CalibrationTruth::default()
        };
        let r = CalibrationReport::new(&c, &truth).unwrap();
        assert!(r.separation_scale.is_none() && r.mount_yaw_rad.is_none());
        assert_eq!(r.time_offset_s.unwrap().truth, Some(0.031));
        let json = serde_json::to_string(&r).unwrap();
        assert!(
            !json.contains("separation") && !json.contains("null"),
            "{json}"
        );
        let name = "tagnav".to_string();
        let table = calibration_table([(&name, &r)]);
        assert!(table.contains("+30.000") && table.contains("ms"), "{table}");
        assert!(table.contains("+31.000"), "{table}");
        let none = Calibration {
            wheel_scale_left: None,
            wheel_scale_right: None,
            ..c
        };
        let none = Calibration {
            time_offset_s: None,
            ..none
        };
        assert!(CalibrationReport::new(&none, &truth).is_none());
    }
}
