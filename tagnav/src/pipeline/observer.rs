//! Watching a run as it happens, beside its [`RunLog`](super::RunLog): what a streaming
//! output (the results bag of `localize` and `sim`, a live publisher) implements, so that
//! it needs no copy of the log and its memory does not grow with the run.

use super::{Estimator, FrameResult};
use tagnav_core::GrayImage;
use tagnav_io::IoError;

/// Sees each camera frame and each logged step of a run, in the log's order.
pub trait RunObserver {
    /// A camera frame was processed: its image, if it had one, and what it gave.
    fn frame(&mut self, image: Option<&GrayImage>, result: &FrameResult) -> Result<(), IoError>;
    /// The estimates at `time` (s) were logged: `estimator` is the estimator after it.
    fn step(&mut self, time: f64, estimator: &Estimator) -> Result<(), IoError>;
    /// The frame just seen by [`RunObserver::frame`] is fused: `estimator` holds the
    /// filters after it (a live publisher sends the new estimate at once). By default
    /// nothing.
    fn fused(&mut self, _result: &FrameResult, _estimator: &Estimator) -> Result<(), IoError> {
        Ok(())
    }
    /// The filters were set to a given pose (a live node's `/initialpose`): `estimator`
    /// holds them after it. By default nothing.
    fn prior(
        &mut self,
        _prior: &tagnav_io::PosePrior,
        _estimator: &Estimator,
    ) -> Result<(), IoError> {
        Ok(())
    }
}
