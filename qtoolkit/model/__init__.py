"""The toolkit's own equations of motion: symbolic derivation, compiled model, code generation."""
