//! Serial-chain rigid-body dynamics (issue 3): spatial algebra, RNEA, mass matrix, forward
//! dynamics, and the TOPP coefficients of joint torque limits (thesis Eq. 3.5).
