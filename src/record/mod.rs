//! Recordings (in progress).
