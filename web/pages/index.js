// The station shell's one entry module (index.html loads only this): every page module is imported here, so all
// of them have registered their listeners before the shell signs in and opens the event stream.
import { api } from "../lib/api.js";
import { plotChart } from "../lib/plot.js";
import { station } from "../lib/station.js";
import { start } from "./shell.js";
import { cams } from "./setup.js";
import "./wavemaker.js";
import "./probes.js";
import "./record.js";
import "./archive.js";
import "./review.js";
import "./motion.js";

// What the browser tests (and a curious user's console) may inspect; nothing in the pages reads it.
window.tankside = { api, plotChart, cameras: cams, station };

start();
