//! `fringe-sim`: the virtual rig. Ray-cast scenes rendered through a pinhole camera and a
//! pinhole projector, with known ground truth.
