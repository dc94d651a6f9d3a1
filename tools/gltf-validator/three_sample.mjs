// Plays a GLB's first animation in three.js (GLTFLoader and AnimationMixer,
// in node) and prints, as JSON, the morph-target weights of its first mesh
// and the rotation of the animated node at each given time, and what a
// viewer draws it with: the mesh's size in metres (its box after the node
// transforms) and whether it has normals:
//   node three_sample.mjs FILE.glb T1 T2 ...
import { readFileSync } from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

const [file, ...times] = process.argv.slice(2);
const bytes = readFileSync(file);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
new GLTFLoader().parse(buffer, "", (gltf) => {
  let mesh = null;
  gltf.scene.traverse((o) => {
    if (!mesh && o.isMesh && o.morphTargetInfluences) mesh = o;
  });
  if (!mesh) throw new Error(`${file}: no mesh with morph targets`);
  const clip = gltf.animations[0];
  if (!clip) throw new Error(`${file}: no animation`);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  mixer.clipAction(clip).play();
  const names = Object.keys(mesh.morphTargetDictionary).sort(
    (a, b) => mesh.morphTargetDictionary[a] - mesh.morphTargetDictionary[b],
  );
  const samples = times.map((t) => {
    mixer.setTime(Number(t));
    const q = mesh.quaternion;
    return {
      time: Number(t),
      weights: Array.from(mesh.morphTargetInfluences),
      rotation: [q.x, q.y, q.z, q.w],
    };
  });
  mixer.setTime(0);
  gltf.scene.updateMatrixWorld(true);
  const size = new THREE.Box3().setFromObject(mesh).getSize(new THREE.Vector3());
  const normals = mesh.geometry.getAttribute("normal") !== undefined;
  console.log(JSON.stringify({
    duration: clip.duration, names, samples, size_m: [size.x, size.y, size.z], normals,
  }));
}, (e) => {
  console.error(`${file}: ${e}`);
  process.exit(1);
});
