"""Finding the person in a picture: joints and silhouette (issue 15)."""
