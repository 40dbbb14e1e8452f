"""Vision: the hand's position in a depth image (:mod:`.handtrack`), gestures from hand landmarks
(:mod:`.gestures`), and the MediaPipe adapter that finds landmarks in images (:mod:`.mediapipe`)."""
