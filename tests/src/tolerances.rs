//! The tolerance table: every bound a golden test compares with, and why it is that size.
