//! Shared by the kohonav nodes.
