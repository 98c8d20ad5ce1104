//! TÆMS task trees, Design-to-Criteria scheduling and GPGP coordination.
//!
//! Pure: no sockets, no threads, no clock reads. Time is always an argument.
