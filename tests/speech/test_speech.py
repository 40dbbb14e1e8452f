"""Speech: WAV reading, the streamed recogniser, speech audio in recordings, the CLI, synthetic voices."""

from __future__ import annotations

import dataclasses
import json
import shutil
import wave
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from armcli.cli.app import app
from armcli.devices.base import LiveDevice
from armcli.errors import SpeechError
from armcli.events import HandSample, Speech, SpeechAudio
from armcli.formats.population import load_population
from armcli.formats.recording import read_recording, write_recording
from armcli.speech import corpus as speech_corpus
from armcli.speech import synth
from armcli.speech.audio import SAMPLE_RATE_HZ, read_wav, to_16k, write_wav
from armcli.speech.recognizer import SpeechSettings, likelier_command
from armcli.speech.synth import Voice, place_speech, synthesize

SPEECH_INSTALLED = all(__import__("importlib").util.find_spec(m) for m in ("pocketsphinx", "onnxruntime", "livekit"))
needs_speech = pytest.mark.skipif(not SPEECH_INSTALLED, reason="the speech extra is not installed")
needs_flite = pytest.mark.skipif(shutil.which("flite") is None, reason="flite is not installed")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


def require_speech():
    if not SPEECH_INSTALLED:
        pytest.skip("the speech extra (pocketsphinx, onnxruntime, livekit-wakeword) is not installed")


def test_the_likelier_command_and_its_probability():
    assert likelier_command([0.1, 0.3, 0.6]) == ("drop", 0.6, 0.1)
    assert likelier_command([0.9, 0.05, 0.05]) == ("pick", 0.05, 0.9)  # a tie goes to pick


@pytest.fixture(scope="module")
def recognizer():
    require_speech()
    from armcli.speech.recognizer import Recognizer

    return Recognizer()


@pytest.fixture(scope="module")
def transcriber():
    require_speech()
    from armcli.speech.recognizer import Recognizer

    return Recognizer(transcribe=True)


def spoken(text: str, engine: str = "flite", voice: str = "kal16") -> np.ndarray:
    return place_speech(synthesize(text, Voice(engine, voice)), 1.0, None, np.random.default_rng(0))


def write_pcm(path, samples, rate, width=2, channels=1):
    with wave.open(str(path), "wb") as out:
        out.setnchannels(channels)
        out.setsampwidth(width)
        out.setframerate(rate)
        out.writeframes(samples.tobytes())


# -- WAV files -----------------------------------------------------------------------------------------------


def test_wav_round_trip_and_resampling(tmp_path):
    tone = (8000 * np.sin(2 * np.pi * 440 * np.arange(SAMPLE_RATE_HZ) / SAMPLE_RATE_HZ)).astype(np.int16)
    write_wav(tmp_path / "a.wav", tone)
    assert np.array_equal(read_wav(tmp_path / "a.wav"), tone)
    slow = (8000 * np.sin(2 * np.pi * 440 * np.arange(22050) / 22050)).astype("<i2")
    write_pcm(tmp_path / "b.wav", slow, 22050)
    back = read_wav(tmp_path / "b.wav")
    assert len(back) == SAMPLE_RATE_HZ
    # Still a 440 Hz tone of the same level after the polyphase resampling.
    spectrum = np.abs(np.fft.rfft(back))
    assert abs(np.argmax(spectrum) - 440) <= 1
    assert abs(np.sqrt(np.mean(back[1000:-1000].astype(float) ** 2)) - 8000 / np.sqrt(2)) < 100


def test_wav_stereo_8_and_32_bit(tmp_path):
    left = np.full(1600, 1000, "<i2")
    write_pcm(tmp_path / "s.wav", np.stack([left, -left], 1).ravel(), SAMPLE_RATE_HZ, channels=2)
    assert np.all(read_wav(tmp_path / "s.wav") == 0)
    write_pcm(tmp_path / "u8.wav", np.full(1600, 192, np.uint8), SAMPLE_RATE_HZ, width=1)
    assert np.all(read_wav(tmp_path / "u8.wav") == 64 * 256)
    write_pcm(tmp_path / "i32.wav", np.full(1600, 1000 * 65536, "<i4"), SAMPLE_RATE_HZ, width=4)
    assert np.all(read_wav(tmp_path / "i32.wav") == 1000)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: None, "file not found"),
        (lambda p: p.write_bytes(b"RIFF not really a wave file"), "not a PCM WAV file"),
        (lambda p: write_pcm(p, np.zeros(0, "<i2"), SAMPLE_RATE_HZ), "no audio samples"),
        (lambda p: p.mkdir(), "is a folder"),
    ],
)
def test_bad_wav_files_name_the_file(tmp_path, make, message):
    path = tmp_path / "x.wav"
    make(path)
    with pytest.raises(SpeechError, match=message) as info:
        read_wav(path)
    assert str(path) in str(info.value)


def test_to_16k_keeps_16k_audio_and_clips():
    assert np.array_equal(to_16k(np.array([1.0, -2.0, 40000.0]), SAMPLE_RATE_HZ), [1, -2, 32767])


@pytest.mark.parametrize(
    "field, value",
    [("min_confidence", 1.5), ("endpoint_ratio", 1.5), ("endpoint_window_s", float("nan")), ("vad_mode", 7)],
)
def test_bad_speech_settings(field, value):
    with pytest.raises(SpeechError, match=field):
        SpeechSettings(**{field: value})


# -- the recogniser ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "a, b, apart",
    [
        ("P IH K", "K IH K", True),
        ("P IH K", "P IH", True),
        ("D R AA P", "D AA P", True),
        ("P IH K", "P IH K S", True),
        ("P IH K", "P IH K", False),
        ("P IH K", "K IH T", False),
        ("D R AA P", "D R AA P T S", False),
        ("P IH K", "S P IH K", True),
    ],
)
def test_one_phone_apart(a, b, apart):
    from armcli.speech.recognizer import _one_phone_apart

    assert _one_phone_apart(tuple(a.split()), tuple(b.split())) is apart
    assert _one_phone_apart(tuple(b.split()), tuple(a.split())) is apart


def test_competitors_are_near_misses_but_not_the_command_plus_a_sound(tmp_path):
    from armcli.speech.recognizer import competitor_words, grip_grammar

    dictionary = tmp_path / "dict"
    dictionary.write_text(
        "\n".join(
            [
                "pick P IH K",
                "drop D R AA P",
                "kick K IH K",
                "tick T IH K",
                "crop K R AA P",
                "drip D R IH P",
                "picks P IH K S",
                "dropped D R AA P T",
                "picht P IH K T",
                "prop P R AA P",
                "rock R AA K",
                "sick S IH K",
                "sick(2) S IY K",
                "o'pick OW P IH K",
                "hello HH AH L OW",
            ]
        )
        + "\n"
    )
    words = competitor_words(dictionary)
    assert words == ["crop", "drip", "kick", "prop", "sick", "tick"]
    assert "<other> = crop | drip | kick | prop | sick | tick;" in grip_grammar(words)


# Clean speech from voices the verifier was trained on (rms, kal16); how it does on voices it never heard is
# measured by benchmarks/bench_speech.py on the corpus's held-out half.
@needs_flite
@pytest.mark.parametrize(
    "phrase, command", [("pick", "pick"), ("pick it up", "pick"), ("drop", "drop"), ("drop it", "drop")]
)
@pytest.mark.slow
@pytest.mark.parametrize("voice", ["rms", "kal16"])
def test_clean_commands_are_recognised(recognizer, phrase, command, voice):
    heard = recognizer.recognize(spoken(phrase, voice=voice))
    assert [h.command for h in heard] == [command]
    h = heard[0]
    assert 0.1 < h.start_s < h.end_s < h.known_s and 0 < h.latency_s <= 0.5
    assert h.candidate == command and SpeechSettings().min_confidence <= h.confidence <= 1


@pytest.mark.slow
@needs_flite
@pytest.mark.parametrize("phrase", ["hello robot", "stop", "shop", "okay"])
@pytest.mark.parametrize("voice", ["rms", "kal16"])
def test_other_words_are_rejected(recognizer, phrase, voice):
    heard = recognizer.recognize(spoken(phrase, voice=voice))
    assert heard and all(h.command == "" for h in heard)


@pytest.mark.slow
@needs_speech
@pytest.mark.parametrize("kind", speech_corpus.NOISES)
def test_noise_alone_gives_no_command(recognizer, kind):
    for level in (100.0, 3000.0, 12000.0):
        audio = speech_corpus.noise(kind, level, np.random.default_rng(3))
        assert not [h for h in recognizer.recognize(audio) if h.command]


@needs_speech
def test_silence_gives_nothing(recognizer):
    assert recognizer.recognize(np.zeros(2 * SAMPLE_RATE_HZ, np.int16)) == []


@pytest.mark.slow
@needs_flite
def test_streaming_in_any_chunk_size_gives_the_same_verdict(transcriber):
    audio = np.concatenate([spoken("drop it"), spoken("hello robot"), spoken("pick", voice="rms")])
    frame_s = transcriber.stream().frame_s
    whole = transcriber.recognize(audio, chunk_s=frame_s)
    assert [h.command for h in whole] == ["drop", "", "pick"]
    for chunk_s in (0.01, 0.02, 0.037, 0.5, len(audio) / SAMPLE_RATE_HZ):
        again = transcriber.recognize(audio, chunk_s=chunk_s)
        assert [(h.command, h.grammar_text, h.start_s, h.end_s) for h in again] == [
            (h.command, h.grammar_text, h.start_s, h.end_s) for h in whole
        ]
        # The verdict comes at the end of the chunk in which the endpointer closed the utterance.
        assert all(0 <= a.known_s - b.known_s < chunk_s + 1e-9 for a, b in zip(again, whole))


@pytest.mark.slow
@needs_flite
def test_the_transcript_changes_no_verdict(recognizer, transcriber):
    audio = np.concatenate([spoken("drop it"), spoken("hello robot"), spoken("pick", voice="rms"), spoken("kick")])
    plain, transcribed = recognizer.recognize(audio), transcriber.recognize(audio)
    assert [h.grammar_text for h in plain] == [None] * 4 and [h.grammar_score for h in plain] == [None] * 4
    # The grammar hears flite's "kick" as "pick it"; the verifier rejects it all the same.
    assert [h.grammar_text for h in transcribed] == ["drop it", "poke", "pick it", "pick it"]
    assert [h.command for h in plain] == ["drop", "", "pick", ""]
    assert all(0 < h.grammar_score < 1 for h in transcribed)
    strip = [dataclasses.replace(h, grammar_text=None, grammar_score=None) for h in transcribed]
    assert strip == plain


@needs_flite
def test_a_stream_ended_mid_utterance_still_gives_its_verdict(recognizer):
    audio = spoken("drop it")
    cut = audio[: int(len(audio) - 0.75 * SAMPLE_RATE_HZ)]  # the stream stops right after the speech
    stream = recognizer.stream()
    assert stream.feed(cut) == []
    heard = stream.close()
    assert [h.command for h in heard] == ["drop"] and heard[0].known_s == pytest.approx(len(cut) / SAMPLE_RATE_HZ)


@needs_flite
@pytest.mark.parametrize("extra_samples", [0, 1])
def test_a_stream_ending_on_a_frame_boundary_is_fine(recognizer, extra_samples):
    audio = spoken("drop it")
    frame = int(round(recognizer.stream().frame_s * SAMPLE_RATE_HZ))
    cut = audio[: (len(audio) - int(0.75 * SAMPLE_RATE_HZ)) // frame * frame + extra_samples]
    assert [h.command for h in recognizer.recognize(cut)] == ["drop"]


@needs_speech
def test_chunks_must_be_int16(recognizer):
    with pytest.raises(SpeechError, match="int16"):
        recognizer.stream().feed(np.zeros(160))


def test_missing_pocketsphinx_is_a_hint(monkeypatch):
    import builtins

    from armcli.speech import recognizer as speech

    real_import = builtins.__import__

    def no_pocketsphinx(name, *args, **kwargs):
        if name == "pocketsphinx":
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pocketsphinx)
    with pytest.raises(SpeechError, match=r"pip install 'armcli\[speech\]'"):
        speech.Recognizer()


# -- recordings whose speech is audio ------------------------------------------------------------------------


def recording_with_audio(tmp_path, wav_name="say.wav"):
    from armcli.formats.toml_files import arm_to_mapping, load_arm, load_world
    from armcli.formats.world import layout_to_mapping

    header = {
        "format": "armcli.recording",
        "version": 1,
        "interface": "depth",
        "task": 1,
        "trials": 1,
        "time_limit_s": 5.0,
        "seed": 0,
        "participant": "P01",
        "dt_s": 1 / 60,
        "arm": arm_to_mapping(load_arm()),
        "world": layout_to_mapping(load_world()),
    }
    events = [HandSample(0.0, 0.0, 0.05, 0.75), SpeechAudio(1.0, wav_name)]
    path = tmp_path / "rec.jsonl"
    write_recording(path, header, events)
    return path


def test_speech_audio_events_round_trip(tmp_path):
    path = recording_with_audio(tmp_path)
    _, events = read_recording(path)
    assert events[1] == SpeechAudio(1.0, "say.wav")


@pytest.mark.slow
@needs_flite
def test_a_session_runs_the_recogniser_on_speech_audio(tmp_path, recognizer):
    from armcli.speech.replay import resolve_speech_audio

    write_wav(tmp_path / "say.wav", spoken("pick it up"))
    path = recording_with_audio(tmp_path)
    _, events = read_recording(path)
    resolved = resolve_speech_audio(events, tmp_path, str(path), recognizer)
    expected_t = 1.0 + recognizer.recognize(spoken("pick it up"))[0].known_s
    assert resolved == [HandSample(0.0, 0.0, 0.05, 0.75), Speech(expected_t, "pick")]
    # Through the CLI the session sees the command at that time and saves it in its own recording.
    saved = tmp_path / "saved.jsonl"
    result = CliRunner().invoke(
        app, ["session", "--interface", "depth", "--recording", str(path), "--save-recording", str(saved), "--json"]
    )
    assert result.exit_code == 0, result.output
    assert Speech(expected_t, "pick") in read_recording(saved)[1]


@pytest.mark.slow
def test_missing_speech_audio_is_one_line(tmp_path):
    require_speech()
    path = recording_with_audio(tmp_path, "gone.wav")
    result = CliRunner().invoke(app, ["session", "--interface", "depth", "--recording", str(path)])
    assert result.exit_code == 2
    assert f"{path}: speech_audio at t=1 s: {tmp_path / 'gone.wav'}: file not found" in result.output
    assert "Traceback" not in result.output


# -- scripted participants that speak ------------------------------------------------------------------------


def speaking_session(listener):
    from armcli.formats.toml_files import load_arm, load_world
    from armcli.sim.participants import draw_participant
    from armcli.sim.participants.population import participant_rng
    from armcli.sim.session import SessionConfig, run_session
    from armcli.sim.tasks import TaskRules

    config = SessionConfig("depth", TaskRules(1, 3, 30.0), "P01", 4)
    params = dataclasses.replace(
        draw_participant("P01", participant_rng(4, "P01", 2), load_population()), grip_mode="speech"
    )
    return run_session(load_arm(), load_world(), config, params=params, listener=listener)


def test_participants_speak_through_the_listener():
    said = []

    def listener(phrase):
        said.append(phrase)
        return [(0.5, {"pick": "pick", "pick it up": "pick", "drop": "drop", "drop it": "drop"}[phrase])]

    result = speaking_session(listener)
    speech = [e for e in result.events if isinstance(e, Speech)]
    assert said and set(said) <= {"pick", "pick it up"} and len(speech) == len(said)
    assert sum(r.success for r in result.trials) == 3


def test_participants_say_it_again_when_not_understood():
    calls = []

    def deaf(phrase):
        calls.append(phrase)
        return []

    result = speaking_session(deaf)
    assert not any(r.success for r in result.trials)
    assert not [e for e in result.events if isinstance(e, Speech)]
    assert len(calls) >= 3 * 3  # not understood, they say it again (and again) in every trial


@pytest.mark.slow
@needs_espeak
def test_synthetic_listener_is_repeatable():
    require_speech()
    first = synth.SyntheticListener("P01", 0)
    again = synth.SyntheticListener("P01", 0)
    assert first.voice == again.voice
    heard = [first("drop it") for _ in range(3)]
    assert heard == [again("drop it") for _ in range(3)]
    assert all(0 < delay < 2.0 and command == "drop" for said in heard for delay, command in said)


# -- synthesis and the corpus --------------------------------------------------------------------------------


def test_missing_synthesiser_names_the_package(monkeypatch):
    monkeypatch.setattr(synth.shutil, "which", lambda name: None)
    with pytest.raises(synth.SynthError, match=r"espeak-ng is not installed \(Debian: apt install espeak-ng\)"):
        synthesize("pick", Voice("espeak", "en-us"))


@needs_espeak
def test_espeak_voice_rate_and_pitch_change_the_audio():
    base = synthesize("pick it up", Voice("espeak", "en-us"))
    assert base.dtype == np.int16 and 0.3 < len(base) / SAMPLE_RATE_HZ < 2.0
    assert len(synthesize("pick it up", Voice("espeak", "en-us", rate=0.75))) > 1.2 * len(base)
    assert not np.array_equal(synthesize("pick it up", Voice("espeak", "en-us", pitch=80)), base)


def test_corpus_halves_are_disjoint_in_voices_and_held_out_words():
    clips = speech_corpus.corpus_clips()
    tune = {(c.engine, c.voice) for c in clips if c.half == "tune"}
    held = {(c.engine, c.voice) for c in clips if c.half == "held"}
    assert tune and held and not tune & held
    tune_words = {c.text for c in clips if c.half == "tune" and c.kind == "other"}
    assert not tune_words & set(speech_corpus.HELD_OUT_WORDS)
    assert {c.text for c in clips if c.half == "held"} >= set(speech_corpus.HELD_OUT_WORDS)
    assert len({c.name for c in clips}) == len(clips)
    assert clips == speech_corpus.corpus_clips()  # the same seeds every time


def test_noise_has_the_asked_level():
    for kind in speech_corpus.NOISES:
        sound = speech_corpus.noise(kind, 1000.0, np.random.default_rng(1)).astype(float)
        assert np.sqrt(np.mean(sound**2)) == pytest.approx(1000.0, rel=0.01)
    with pytest.raises(ValueError, match="unknown noise"):
        speech_corpus.noise("purple", 1.0, np.random.default_rng(1))


def test_placed_speech_has_the_asked_snr():
    tone = 10000 * np.sin(np.arange(8000) / 5.0)
    clip = place_speech(tone, 1.0, 20.0, np.random.default_rng(2)).astype(float)
    lead = clip[: int(0.4 * SAMPLE_RATE_HZ)]
    speech_power = np.mean(clip[int(0.4 * SAMPLE_RATE_HZ) : int(0.4 * SAMPLE_RATE_HZ) + 8000] ** 2)
    assert 10 * np.log10(speech_power / np.mean(lead**2)) == pytest.approx(20.0, abs=0.5)


# -- the CLI -------------------------------------------------------------------------------------------------


@pytest.mark.slow
@needs_flite
def test_speech_command_prints_what_it_heard(tmp_path):
    require_speech()
    write_wav(tmp_path / "drop.wav", spoken("drop it"))
    write_wav(tmp_path / "hello.wav", spoken("hello robot", voice="rms"))
    write_wav(tmp_path / "quiet.wav", np.zeros(SAMPLE_RATE_HZ, np.int16))
    runner = CliRunner()
    result = runner.invoke(
        app, ["speech", str(tmp_path / "drop.wav"), str(tmp_path / "hello.wav"), str(tmp_path / "quiet.wav")]
    )
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert " s  drop 1.00 -> drop, known at" in lines[0] and "s after speech)" in lines[0]
    assert "grammar" not in result.output
    assert "rejected" in lines[1] and lines[2].endswith("quiet.wav: no speech")
    data = json.loads(runner.invoke(app, ["speech", "--json", str(tmp_path / "drop.wav")]).output)
    [utterance] = data[0]["utterances"]
    assert utterance["command"] == "drop" and utterance["latency_s"] <= 0.5 and utterance["heard"] is None
    result = runner.invoke(app, ["speech", "--transcript", str(tmp_path / "drop.wav")])
    assert "grammar heard 'drop it'  drop 1.00 -> drop" in result.output
    data = json.loads(runner.invoke(app, ["speech", "--json", "--transcript", str(tmp_path / "drop.wav")]).output)
    [utterance] = data[0]["utterances"]
    assert utterance["heard"] == "drop it" and 0 < utterance["grammar_score"] < 1


def test_speech_command_bad_input_is_one_line(tmp_path):
    result = CliRunner().invoke(app, ["speech", str(tmp_path / "none.wav")])
    assert result.exit_code == 2 and result.output.strip() == f"Error: {tmp_path / 'none.wav'}: file not found"
    write_wav(tmp_path / "a.wav", np.zeros(160, np.int16))
    result = CliRunner().invoke(app, ["speech", "--chunk-ms", "nan", str(tmp_path / "a.wav")])
    assert result.exit_code == 2 and "--chunk-ms" in result.output


# -- the microphone ------------------------------------------------------------------------------------------


class FakeSoundDevice:
    """Stands in for sounddevice: its input stream plays ``audio`` to the callback from another thread."""

    class PortAudioError(Exception):
        pass

    def __init__(self, audio=None):
        self.audio = audio
        self.done = False

    def RawInputStream(self, samplerate, channels, dtype, device, blocksize, callback):  # noqa: N802
        if self.audio is None:
            raise self.PortAudioError("Error querying device -1")
        assert (samplerate, channels, dtype) == (SAMPLE_RATE_HZ, 1, "int16")
        fake = self

        class Stream:
            def __enter__(self):
                import threading

                def play():
                    for start in range(0, len(fake.audio), blocksize):
                        callback(fake.audio[start : start + blocksize].tobytes(), blocksize, None, None)
                    fake.done = True

                self.thread = threading.Thread(target=play)
                self.thread.start()
                return self

            def __exit__(self, *exc):
                self.thread.join()

        return Stream()


@needs_flite
def test_the_microphone_streams_blocks_to_the_recogniser(monkeypatch, recognizer):
    from armcli.devices import microphone

    audio = np.concatenate([spoken("pick it up"), spoken("hello robot", voice="rms")])
    fake = FakeSoundDevice(audio)
    monkeypatch.setitem(__import__("sys").modules, "sounddevice", fake)
    heard = list(microphone.listen(recognizer.stream(), stop=lambda: fake.done))
    # Stopping keeps what the device had delivered: the same verdicts as the whole file.
    assert [h.command for h in heard] == ["pick", ""]
    assert [(h.command, h.start_s) for h in heard] == [(h.command, h.start_s) for h in recognizer.recognize(audio)]


def test_no_microphone_is_one_line(monkeypatch):
    require_speech()
    monkeypatch.setitem(__import__("sys").modules, "sounddevice", FakeSoundDevice(None))
    result = CliRunner().invoke(app, ["speech", "--mic"])
    assert result.exit_code == 2
    assert result.output.strip() == "Error: no microphone: Error querying device -1"


def test_missing_portaudio_is_a_hint(monkeypatch):
    require_speech()
    monkeypatch.setitem(__import__("sys").modules, "sounddevice", None)  # import fails
    result = CliRunner().invoke(app, ["speech", "--mic"])
    assert result.exit_code == 2 and "apt install libportaudio2" in result.output


# -- studies -------------------------------------------------------------------------------------------------


def test_recordings_with_speech_audio_must_be_recognised_first():
    from armcli.sim.session import RecordedSource

    with pytest.raises(Exception, match="must be recognised"):
        RecordedSource([SpeechAudio(0.0, "a.wav")])


@pytest.mark.slow
@needs_espeak
def test_a_study_can_make_its_participants_speak(tmp_path):
    require_speech()
    from armcli.study.runner import plan_runs, run_job
    from armcli.study.spec import load_study

    (tmp_path / "study.toml").write_text(
        'format_version = 1\nname = "talk"\ninterfaces = ["depth"]\ntasks = [1]\ntrials = 1\n'
        'time_limit_s = 60.0\ncounterbalance = "none"\n'
        "[participants]\ncount = 1\nseed = 6\nspeech_audio = true\n"
        "[participants.population]\nmisrecognition = { uniform = [0.99, 0.999] }\n"
    )
    spec = load_study(tmp_path)
    [job] = plan_runs(spec)
    assert job.voice_seed == 6
    # The fixed-rate model would miss nearly every word at this misrecognition rate; through the recogniser
    # only its own misses count: this participant's "pick" is heard and the object grabbed (a pick said
    # while the gripper is still short of the object fails, and they say it again once closer).
    folder = run_job(dataclasses.replace(job, params={**job.params, "grip_mode": "speech"}))
    _, events = read_recording(Path(folder) / "events.jsonl.gz")
    heard = [e.token for e in events if isinstance(e, Speech)]
    assert heard and set(heard) == {"pick"}
    header, _ = read_recording(Path(folder) / "events.jsonl.gz")
    listener = header["segments"][0]["speech_listener"]
    assert listener["engine"] == "espeak" and listener["recognizer"]
    assert "True" in (Path(folder) / "trials.csv").read_text().splitlines()[1].split(",")


def test_study_speech_audio_must_be_true_or_false(tmp_path):
    from armcli.errors import StudyError
    from armcli.study.spec import load_study

    (tmp_path / "study.toml").write_text(
        'format_version = 1\nname = "x"\n[participants]\ncount = 1\nspeech_audio = "yes"\n'
    )
    with pytest.raises(StudyError, match="participants.speech_audio"):
        load_study(tmp_path)


def record_live(monkeypatch, camera, microphone, args):
    """``armcli record ARGS`` with a stand-in camera class and microphone, and an empty terminal."""
    import contextlib
    import os
    import sys

    import armcli.cli.live
    import armcli.devices.realsense

    monkeypatch.setitem(sys.modules, "sounddevice", microphone)
    read_end, write_end = os.pipe()
    monkeypatch.setattr(armcli.cli.live, "cbreak", lambda fd: contextlib.nullcontext())
    monkeypatch.setattr(armcli.cli.live, "stdin_fd", lambda: read_end)
    monkeypatch.setattr(armcli.devices.realsense, "CameraSource", camera)
    try:
        return CliRunner().invoke(app, ["record", *args])
    finally:
        os.close(read_end)
        os.close(write_end)


@pytest.mark.slow
@needs_flite
def test_a_live_depth_session_hears_the_microphone(tmp_path, monkeypatch):
    """armcli record --mic: a stand-in camera holds the hand still, the stand-in microphone says "pick it
    up"; the recording gets the recognised command and the audio is saved beside it."""
    require_speech()

    class StillCamera(LiveDevice):
        def __init__(self):
            self.lost_at = None

        def wants_observation(self, t):
            return False

        def events_until(self, t, observation=None):
            if t >= 2.5:
                self.lost_at = t
                return []
            return [HandSample(t, 0.0, 0.05, 0.75)]

    said = spoken("pick it up")
    out = tmp_path / "talk.jsonl"
    result = record_live(
        monkeypatch, StillCamera, FakeSoundDevice(said), ["-i", "depth", "--mic", "--trials", "1", "--out", str(out)]
    )
    assert result.exit_code == 2 and "went away at" in result.output, result.output
    header, events = read_recording(out, "depth")
    [command] = [e for e in events if isinstance(e, Speech)]
    assert command.token == "pick" and 1.0 < command.t < 2.5
    assert header["segments"][0]["microphone_audio"] == "talk.wav"
    assert np.array_equal(read_wav(tmp_path / "talk.wav"), said)


def test_mic_is_for_the_depth_interface():
    result = CliRunner().invoke(app, ["record", "-i", "keyboard", "--mic", "--out", "x.jsonl"])
    assert result.exit_code == 2 and "--interface depth" in result.output


@pytest.mark.slow
def test_record_with_no_microphone_closes_the_camera_and_says_so(tmp_path, monkeypatch):
    require_speech()
    closed = []

    class Camera(LiveDevice):
        lost_at = None

        def close(self):
            closed.append(True)

    out = tmp_path / "talk.jsonl"
    result = record_live(monkeypatch, Camera, FakeSoundDevice(None), ["-i", "depth", "--mic", "--out", str(out)])
    assert result.exit_code == 2 and result.output.strip() == "Error: no microphone: Error querying device -1"
    assert closed and not out.exists()
