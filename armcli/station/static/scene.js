// armcli's one 3D renderer (three.js, WebGL), drawn by the station's page and by the replay page: the arm,
// its gripper, the target ball, the object, the bin, the obstacles, the floor grid, and the end effector's
// and the object's shadows on the floor (the depth cue a flat view lacks); the replay adds the end
// effector's path. World frame as armcli's: metres, Y up, the arm's base at the origin.
import * as THREE from "./three.module.min.js";

const COLORS = { arm: 0xd0d4da, joint: 0x7a8593, gripper: 0xf2b632, ball: 0x3fa7ff, object: 0xe0523f,
  carried: 0xff8a3d, bin: 0x6f8f5f, obstacle: 0x9a7a5a, floor: 0x2c3138, grid: 0x48515c };

export class Scene {
  constructor(canvas) {
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x20242a);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.02, 50);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x30343a, 1.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(1.5, 3, 1);
    this.scene.add(sun);
    const floor = new THREE.Mesh(new THREE.PlaneGeometry(6, 6), new THREE.MeshLambertMaterial({ color: COLORS.floor }));
    floor.rotation.x = -Math.PI / 2;
    this.scene.add(floor);
    const grid = new THREE.GridHelper(4, 40, COLORS.grid, COLORS.grid);
    grid.position.y = 0.001;
    this.scene.add(grid);
    this.links = [];
    this.joints = [];
    const linkMaterial = new THREE.MeshLambertMaterial({ color: COLORS.arm });
    const jointMaterial = new THREE.MeshLambertMaterial({ color: COLORS.joint });
    for (let i = 0; i < 4; i++) {
      const link = new THREE.Mesh(new THREE.CylinderGeometry(0.025, 0.025, 1, 16), linkMaterial);
      this.links.push(link);
      this.scene.add(link);
    }
    for (let i = 0; i < 4; i++) {
      const joint = new THREE.Mesh(new THREE.SphereGeometry(0.035, 16, 12), jointMaterial);
      this.joints.push(joint);
      this.scene.add(joint);
    }
    this.base = new THREE.Mesh(new THREE.CylinderGeometry(0.09, 0.11, 0.04, 24), jointMaterial);
    this.base.position.y = 0.02;
    this.scene.add(this.base);
    this.gripper = new THREE.Mesh(new THREE.SphereGeometry(0.03, 20, 14),
      new THREE.MeshLambertMaterial({ color: COLORS.gripper }));
    this.ball = new THREE.Mesh(new THREE.SphereGeometry(0.018, 16, 12),
      new THREE.MeshLambertMaterial({ color: COLORS.ball, transparent: true, opacity: 0.8 }));
    this.scene.add(this.gripper, this.ball);
    this.shadowMaterial = new THREE.MeshBasicMaterial({ color: 0x000000, transparent: true, opacity: 0.45 });
    this.gripperShadow = this.blob(0.03);
    this.objectShadow = this.blob(0.03);
    this.object = null;
    this.path = null;
    this.statics = [];
    this.up = new THREE.Vector3(0, 1, 0);
  }

  blob(radius) {
    const disc = new THREE.Mesh(new THREE.CircleGeometry(radius, 24), this.shadowMaterial);
    disc.rotation.x = -Math.PI / 2;
    disc.position.y = 0.002;
    this.scene.add(disc);
    return disc;
  }

  box(x, y, z, sx, sy, sz, color) {
    const mesh = new THREE.Mesh(new THREE.BoxGeometry(sx, sy, sz), new THREE.MeshLambertMaterial({ color }));
    mesh.position.set(x, y, z);
    this.scene.add(mesh);
    this.statics.push(mesh);
    return mesh;
  }

  // The scene's fixed parts, from the station's "scene" message.
  setScene(s) {
    for (const mesh of this.statics) this.scene.remove(mesh);
    this.statics = [];
    const [bx, bz, hx, hz, wall, height] = s.bin;
    const h2 = height / 2;
    this.box(bx, h2, bz - hz - wall / 2, 2 * (hx + wall), height, wall, COLORS.bin);
    this.box(bx, h2, bz + hz + wall / 2, 2 * (hx + wall), height, wall, COLORS.bin);
    this.box(bx - hx - wall / 2, h2, bz, wall, height, 2 * hz, COLORS.bin);
    this.box(bx + hx + wall / 2, h2, bz, wall, height, 2 * hz, COLORS.bin);
    for (const [ox, oz, ohx, ohz, oh] of s.obstacles) this.box(ox, oh / 2, oz, 2 * ohx, oh, 2 * ohz, COLORS.obstacle);
    const [radius, objectHeight, shape] = s.object;
    if (this.object) this.scene.remove(this.object);
    const geometry = shape === "cone"
      ? new THREE.ConeGeometry(radius, objectHeight, 24)
      : new THREE.CylinderGeometry(radius, radius, objectHeight, 24);
    this.object = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ color: COLORS.object }));
    this.object.visible = false;
    this.objectHeight = objectHeight;
    this.scene.add(this.object);
    this.objectShadow.scale.setScalar(radius / 0.03);
    this.gripper.scale.setScalar(s.ee_radius / 0.03);
    this.gripperShadow.scale.setScalar(s.ee_radius / 0.03);
  }

  // One state from the station: joint positions (base, shoulder, elbow, wrist, end effector), the ball,
  // the object's floor position (or null), whether it is carried, and the view's pose.
  setState(state, view) {
    const points = state.arm.map(p => new THREE.Vector3(p[0], p[1], p[2]));
    for (let i = 0; i < 4; i++) {
      const a = points[i], b = points[i + 1], link = this.links[i];
      this.joints[i].position.copy(a);
      const along = new THREE.Vector3().subVectors(b, a);
      const length = along.length();
      link.visible = length > 1e-4;
      if (!link.visible) continue;
      link.position.copy(a).addScaledVector(along, 0.5);
      link.scale.set(1, length, 1);
      link.quaternion.setFromUnitVectors(this.up, along.normalize());
    }
    const ee = points[points.length - 1];
    this.gripper.position.copy(ee);
    this.gripperShadow.position.set(ee.x, 0.002, ee.z);
    this.ball.position.set(state.ball[0], state.ball[1], state.ball[2]);
    if (this.object) {
      this.object.visible = state.object !== null;
      this.objectShadow.visible = state.object !== null;
      if (state.object) {
        const lift = state.carrying ? Math.max(ee.y - this.objectHeight / 2, 0) : 0;
        this.object.position.set(state.object[0], this.objectHeight / 2 + lift, state.object[1]);
        this.object.material.color.setHex(state.carrying ? COLORS.carried : COLORS.object);
        this.objectShadow.position.set(state.object[0], 0.002, state.object[1]);
      }
    }
    this.setView(view);
  }

  // A line through points (m), e.g. the end effector's path so far in a trial; an empty list hides it.
  setPath(points) {
    if (this.path) {
      this.scene.remove(this.path);
      this.path.geometry.dispose();
    }
    const geometry = new THREE.BufferGeometry().setFromPoints(points.map(p => new THREE.Vector3(p[0], p[1], p[2])));
    this.path = new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: 0x3fa7ff }));
    this.scene.add(this.path);
  }

  // The view orbits a point in front of the base: yaw as the base's (from +X toward -Z), pitch down from
  // the horizontal, distance in m; the operator looks along the yaw, so the screen's right is the
  // interface's right.
  setView([yaw, pitch, distance]) {
    const forward = new THREE.Vector3(Math.cos(yaw), 0, -Math.sin(yaw));
    const target = forward.clone().multiplyScalar(0.55).add(new THREE.Vector3(0, 0.25, 0));
    this.camera.position.copy(target).addScaledVector(forward, -distance * Math.cos(pitch));
    this.camera.position.y += distance * Math.sin(pitch);
    this.camera.lookAt(target);
  }

  draw() {
    const canvas = this.renderer.domElement;
    const width = canvas.clientWidth, height = canvas.clientHeight;
    if (canvas.width !== width || canvas.height !== height) {
      this.renderer.setSize(width, height, false);
      this.camera.aspect = width / Math.max(height, 1);
      this.camera.updateProjectionMatrix();
    }
    this.renderer.render(this.scene, this.camera);
  }
}
