//! The deployed loop against an independent implementation (written by a helper).
