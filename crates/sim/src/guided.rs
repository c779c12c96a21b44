//! A simulated user for the guided calibration capture ([`fringe_calib::guided`]): the board
//! moved through the poses of a [`CalibSim`], one live frame each, held out of view once.

use std::path::Path;

use fringe_calib::detect::Image;
use fringe_calib::guided::{PoseSource, SourceError};
use fringe_recon::rig::{Pose, Rig};

use crate::calib::CalibSim;

/// The simulated camera of the guided capture and the user in front of it.
#[derive(Debug)]
pub struct SimulatedUser {
    sim: CalibSim,
    rig: Rig,
    poses: Vec<Pose>,
    current: Option<usize>,
    next: usize,
}

impl SimulatedUser {
    /// The user of `sim`'s board poses on `rig`; the third frame shows the board out of view
    /// (600 mm aside), so the loop must say why no corners are found.
    pub fn new(sim: CalibSim, rig: Rig) -> Self {
        let mut poses = sim.board_poses();
        if let Some(first) = poses.first() {
            let mut away = first.clone();
            away.translation[0] += 600.0;
            poses.insert(poses.len().min(2), away);
        }
        Self { sim, rig, poses, current: None, next: 0 }
    }
}

impl PoseSource for SimulatedUser {
    fn grab(&mut self) -> Result<Image, SourceError> {
        let k = self.next;
        let pose = self.poses.get(k).ok_or("the simulated user has no more poses")?;
        self.next += 1;
        self.current = Some(k);
        let g = self.sim.render_board(&self.rig, pose, self.sim.pose_seed(k));
        let data = g.data.iter().map(|&v| f32::from(v)).collect();
        Ok(Image { width: g.width, height: g.height, data })
    }

    fn capture_pose(&mut self, dir: &Path) -> Result<(), SourceError> {
        let k = self.current.ok_or("no live frame yet")?;
        Ok(self.sim.write_pose(&self.rig, &self.poses[k], k, dir)?)
    }
}
