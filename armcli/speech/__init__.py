"""Speech: WAV audio (:mod:`.audio`), the grip-command recogniser (:mod:`.recognizer`) and its verifier
(:mod:`.verifier`), synthetic voices (:mod:`.synth`), the evaluation corpus (:mod:`.corpus`), the verifier's
training (:mod:`.training`) and recordings whose speech is audio (:mod:`.replay`)."""
