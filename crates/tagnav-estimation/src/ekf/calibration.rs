//! What the filter knows of the robot's calibration ([`Calibration`]): each estimated
//! parameter with its standard deviation (module docs of [`super`], "Calibration").

/// One estimated parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard deviation (the square root of the filter's variance).
    pub sigma: f64,
}

/// The calibration states of the filter; a parameter the configuration does not estimate
/// is `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Left wheel's scale error `eps_l`: true travel = measured * (1 + eps_l), i.e. true
    /// radius / nominal radius - 1.
    pub wheel_scale_left: Option<Estimate>,
    /// Right wheel's scale error `eps_r`.
    pub wheel_scale_right: Option<Estimate>,
    /// Wheel separation's scale error `eps_b`: true separation / nominal - 1.
    pub separation_scale: Option<Estimate>,
    /// Camera-odometry time offset `tau` (s): a frame stamped `t` was taken at `t - tau`.
    pub time_offset_s: Option<Estimate>,
    /// Camera mount's yaw error `delta` (rad): the camera is turned by `delta` about its
    /// own vertical axis from the nominal mount (counter-clockwise seen from above).
    pub mount_yaw_rad: Option<Estimate>,
    /// Correlation coefficients of `(eps_l, eps_r, eps_b, tau, delta)` (0 for a parameter
    /// not estimated).
    pub correlation: [[f64; 5]; 5],
}
