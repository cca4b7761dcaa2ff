//! raycast (in progress)
