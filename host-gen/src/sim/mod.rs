//! SAL/SAR image simulation (in progress)
