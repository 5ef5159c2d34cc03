//! Devices whose calls are timed into a shared clock. On the simulator a
//! device call renders a frame or steps physics: that is the robot's time,
//! not the algorithm's, so an example's compute time is its wall time less
//! [`DeviceClock::seconds`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use amb_hw::{
    Actuators, DepthCamera, EffortSensor, HwError, Intrinsics, JointInfo, JointState, JointTarget,
    RgbdFrame, Wrench,
};

/// Wall time spent inside the calls of every [`Timed`] device made with it.
#[derive(Clone, Debug, Default)]
pub struct DeviceClock(Arc<AtomicU64>);

impl DeviceClock {
    /// Total time inside device calls so far (s).
    pub fn seconds(&self) -> f64 {
        self.0.load(Ordering::Relaxed) as f64 * 1e-9
    }
}

/// A device that adds the time of each of its calls to a [`DeviceClock`].
#[derive(Debug)]
pub struct Timed<R> {
    inner: R,
    clock: DeviceClock,
}

impl<R> Timed<R> {
    /// `inner`, timed into `clock`.
    pub fn new(inner: R, clock: &DeviceClock) -> Self {
        Self {
            inner,
            clock: clock.clone(),
        }
    }

    fn time<T>(&mut self, f: impl FnOnce(&mut R) -> T) -> T {
        let t = Instant::now();
        let r = f(&mut self.inner);
        self.clock
            .0
            .fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
        r
    }
}

impl<R: Actuators> Actuators for Timed<R> {
    fn joints(&self) -> &[JointInfo] {
        self.inner.joints()
    }
    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        self.time(|r| r.command(targets))
    }
    fn read_positions(&mut self) -> Result<JointState, HwError> {
        self.time(|r| r.read_positions())
    }
    fn is_settled(&mut self) -> Result<bool, HwError> {
        self.time(|r| r.is_settled())
    }
}

impl<R: DepthCamera> DepthCamera for Timed<R> {
    fn intrinsics(&self) -> Intrinsics {
        self.inner.intrinsics()
    }
    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        self.time(|r| r.grab())
    }
    fn skip(&mut self) -> Result<(), HwError> {
        self.time(|r| r.skip())
    }
}

impl<R: EffortSensor> EffortSensor for Timed<R> {
    fn wrench(&mut self) -> Result<Wrench, HwError> {
        self.time(|r| r.wrench())
    }
    fn readings(&mut self) -> Result<Vec<Wrench>, HwError> {
        self.time(|r| r.readings())
    }
}
