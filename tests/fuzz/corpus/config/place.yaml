vocabulary: {branching: 8, levels: 4}
database:
  verification: {}
landmark_store: {max_views: 4}
