"""Image pre-processing (paper section 2): grey, binary, blobs, features, patterns."""
