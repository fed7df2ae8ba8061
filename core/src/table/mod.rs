//! The binary table file (.topt): writer and validated zero-copy view; see issue 5.
