// The depth interface's hand from the page's webcam: MediaPipe Hands (served by armcli from its optional
// download, nothing from the network) finds the hand in each camera frame, and the page sends its landmarks
// as they are, in the image and in metres, with the frame's time. armcli makes the hand's position, its
// cell and its gesture of them (armcli/vision/webcam.py), so what the page does stays small and the rest is
// tested in Python. A test, or a lab's own tracker, may give a hand source instead: an object
// window.armcliHandSource with start(onFrame) and stop(), calling onFrame(image, world, aspect, pageMs).

function loadScript(src) {
  return new Promise((resolve, reject) => {
    const script = Object.assign(document.createElement("script"), { src });
    script.onload = resolve;
    script.onerror = () => reject(new Error(`could not load ${src}`));
    document.head.append(script);
  });
}

const rounded = points => points.map(p => [p.x, p.y, p.z].map(v => Math.round(v * 1e6) / 1e6));

// MediaPipe Hands on the camera's frames, one at a time (the next frame is taken when the last is done).
class MediaPipeHands {
  constructor(video) { this.video = video; this.running = false; }

  async start(onFrame) {
    this.stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 } });
    this.video.srcObject = this.stream;
    await this.video.play();
    await loadScript("static/hands/hands.js");
    const hands = new window.Hands({ locateFile: file => `static/hands/${file}` });
    hands.setOptions({ maxNumHands: 1, modelComplexity: 1, minDetectionConfidence: 0.6, minTrackingConfidence: 0.5 });
    let stamp = 0;
    hands.onResults(results => {
      this.frames += 1;
      const image = results.multiHandLandmarks && results.multiHandLandmarks[0];
      const world = results.multiHandWorldLandmarks && results.multiHandWorldLandmarks[0];
      if (!image || !world) return;  // no hand in this frame: the ball stops once the hand is lost
      this.hands += 1;
      onFrame(rounded(image), rounded(world), this.video.videoWidth / this.video.videoHeight, stamp);
    });
    await hands.initialize();
    this.hands = 0;
    this.frames = 0;
    this.running = true;
    const next = (now, meta) => {
      if (!this.running) return;
      stamp = meta && meta.captureTime > 0 && meta.captureTime <= performance.now() ? meta.captureTime : now;
      hands.send({ image: this.video }).then(() => this.video.requestVideoFrameCallback(next));
    };
    this.video.requestVideoFrameCallback(next);
  }

  stop() {
    this.running = false;
    if (this.stream) this.stream.getTracks().forEach(track => track.stop());
  }
}

// The webcam for the station: started once (the first depth block), kept until the page closes. Each
// second it tells armcli how many frames it read and in how many it found a hand.
export class Webcam {
  constructor(video, send) {
    this.video = video;
    this.send = send;
    this.source = null;
  }

  get started() { return this.source !== null; }

  async start() {
    if (this.source) return;
    this.source = window.armcliHandSource || new MediaPipeHands(this.video);
    try {
      await this.source.start((image, world, aspect, pageMs) =>
        this.send({ type: "hand_frame", image, world, aspect, page_ms: pageMs }));
    } catch (err) {
      this.send({ type: "webcam_failed", why: String(err).slice(0, 200) });
      return;
    }
    let counted = [0, 0];
    this.timer = setInterval(() => {
      const now = [this.source.frames || 0, this.source.hands || 0];
      this.send({ type: "measured", what: "webcam", fps: now[0] - counted[0], hands: now[1] - counted[1] });
      counted = now;
    }, 1000);
  }

  stop() {
    if (this.timer) clearInterval(this.timer);
    if (this.source) this.source.stop();
  }
}
