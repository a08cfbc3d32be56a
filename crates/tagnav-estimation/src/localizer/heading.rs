//! The fix given the filter's heading (module docs of [`super`], "Heading-aided fix").
//!
//! One tag seen head-on from afar pins the bearing to it and, with the camera's height and
//! tilt known, the range; what it barely constrains is where on the arc about the tag the
//! robot stands: turning about the tag by `beta` moves the robot by `d beta` sideways, and
//! the only cue is the tag's foreshortening, of second order in `beta` (`cos beta`). On
//! the large-arena tour a lone 9 cm tag at 2.5-3.5 m leaves the planar yaw uncertain by
//! 1.5-4 degrees (the fix's own covariance: 0.5 m of position), while the filter's heading,
//! carried by the odometry, is good to 0.2 degree.
//!
//! [`Localizer::localize_with_heading`] re-solves the tags' planar pose with the filter's
//! yaw as one more term of the cost, `(yaw - yaw_prior)^2 / var_prior` (in the same
//! squared-sigma units as the corners'), from the tags-only fix, on its tags. This is not a
//! tags-only pose (the heading is the filter's); its covariance counts the heading, so it
//! must not be fed to the filter the heading came from (that would count the heading twice).

use super::{Localizer, LocalizerMethod};
use tagnav_core::{Belief, Detection, LocalizationStatus, PoseMeasurement};

impl Localizer {
    /// The planar pose of `detections`' tags given the filter's heading from `prior` (see
    /// the module docs): `fix`, the tags-only fix [`Localizer::localize_near`] gave for
    /// these detections, re-solved with the yaw prior `N(prior yaw, prior yaw variance)`,
    /// on the same tags. `None` for the thesis method, an `Unlocalized` prior, a
    /// non-positive or non-finite yaw variance, or a solve that fails.
    pub fn localize_with_heading(
        &self,
        fix: &PoseMeasurement,
        detections: &[Detection],
        prior: &Belief,
    ) -> Option<PoseMeasurement> {
        if self.config.method != LocalizerMethod::Tagnav
            || prior.status == LocalizationStatus::Unlocalized
        {
            return None;
        }
        let var = prior.covariance[(2, 2)];
        if !(var.is_finite() && var > 0.0) {
            return None;
        }
        let (obs, _, _) = self.observations(detections);
        let active: Vec<bool> = obs.iter().map(|o| fix.tags_used.contains(&o.id)).collect();
        let fit = self.solve_planar_capped(
            &obs,
            &active,
            fix.map_from_base,
            self.config.max_iterations,
            Some((prior.map_from_base.theta, var)),
        )?;
        let covariance = self.covariance(&obs, &active, &fit)?;
        Some(self.with_calibration_doubt(PoseMeasurement {
            map_from_base: fit.pose,
            covariance,
            residual_rms_px: (fit.sum_sq_px / fit.n_corners.max(1) as f64).sqrt(),
            ..fix.clone()
        }))
    }
}
