// One classic script for the viewer page and its offline export: three.js and its orbit
// controls on window.THREE, so the page needs no module loader and inlines into one HTML file.
import * as THREE_NS from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

window.THREE = { ...THREE_NS, OrbitControls };
