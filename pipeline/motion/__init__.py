"""What the face does over time: the FACS vocabulary, foreign tracks, keyframes, life."""
