"""The VSC law (Eqs. 21-25), its gains and state, bounds and certificates.

The robust bounds are Remarks 1-2; the certificates are Eq. 26 and Theorem 2.
"""
