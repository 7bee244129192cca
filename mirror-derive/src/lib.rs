//! Proc-macro front end of mirror: a device spec in, a generated controller module out.
