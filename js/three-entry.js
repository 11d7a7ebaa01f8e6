// One classic script for the viewer page and its offline export: the parts of three.js that
// app.js uses, and the orbit controls, on window.THREE, so the page needs no module loader and
// inlines into one HTML file. Naming the parts lets esbuild leave the rest of three.js out.
import {
  Box3, BufferAttribute, BufferGeometry, Color, DoubleSide, Group, Line, LineBasicMaterial,
  LinearSRGBColorSpace, Mesh, MeshBasicMaterial, PerspectiveCamera, Points, PointsMaterial,
  Raycaster, Scene, Vector2, Vector3, WebGLRenderer,
} from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

window.THREE = {
  Box3, BufferAttribute, BufferGeometry, Color, DoubleSide, Group, Line, LineBasicMaterial,
  LinearSRGBColorSpace, Mesh, MeshBasicMaterial, OrbitControls, PerspectiveCamera, Points,
  PointsMaterial, Raycaster, Scene, Vector2, Vector3, WebGLRenderer,
};
