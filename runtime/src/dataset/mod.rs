//! RGB-D datasets on disk: the TUM RGB-D benchmark layout.

pub mod png_io;
pub mod tum;
