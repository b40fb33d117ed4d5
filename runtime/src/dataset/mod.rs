//! RGB-D datasets on disk: the TUM RGB-D benchmark layout.

pub mod png_io;
pub mod tum;

use crate::Error;
use std::fs::File;
use std::path::Path;

/// Opens a dataset file, refusing anything but a regular file (or a link to one): reading a
/// FIFO or a device blocks until someone writes to it, and the control loop would wait there
/// with the last command standing. (A file replaced by a FIFO between the check and the open
/// is not defended against: the folder is the operator's.)
pub(crate) fn open_regular(path: &Path) -> Result<File, Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file (a FIFO or device would block the read)",
            ),
        ));
    }
    File::open(path).map_err(|e| Error::io(path, e))
}

/// A dataset text file, read whole through [`open_regular`].
pub(crate) fn read_text(path: &Path) -> Result<String, Error> {
    use std::io::Read;
    let mut text = String::new();
    open_regular(path)?.read_to_string(&mut text).map_err(|e| Error::io(path, e))?;
    Ok(text)
}
