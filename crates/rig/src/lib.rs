//! `fringe-rig`: hardware behind traits. Projector, camera and turntable traits; real backends;
//! recording and replay transports; the DLPC350 emulator.
