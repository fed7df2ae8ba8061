//! Robust controllable sets (thesis §6.3.2, Eq. 6.18–6.20); see issue 4.
