"""Arrays -> files: images, EXR, video, sheets, labels, all written atomically."""
