"""Measures of a result: rig against a ground truth (CD-J2J/J2B/B2B), skin weights against an
artist's (precision, recall), and a deformation's quality (volume change, creases, folded faces,
lost detail)."""
