"""The paper's claims checked: Section II against the engines, Section III equation by equation, eigenvalues."""
