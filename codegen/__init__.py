"""The hand-written C side of casadi-am code generation (shipped as package data)."""
