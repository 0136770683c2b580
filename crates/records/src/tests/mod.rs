//! The rig readers' tests, per channel through the crate-private [`Recording`](crate::recording::Recording)
//! interface each reader implements, against the committed fixtures (each fixture directory
//! under `tests/data/rig` has the script that wrote it) and files built here: TDMS, MDF 4,
//! UFF 58 and MATLAB, the alignment of channels that start at different times, and the
//! readers over bytes against the readers over files; the time-column check a batch at a
//! time against row by row.

#[path = "../../tests/common/mod.rs"]
mod common;

mod align;
mod mat;
mod mdf4;
mod memory;
mod tdms;
mod time;
mod uff;
