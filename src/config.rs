//! (stub: to be filled by its issue)
