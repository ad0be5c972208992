// A water surface η(row, col) as a colour map on a canvas, seen from above: x (columns, down the flume) to the
// right, y (rows, across) upwards, blue trough … white still water … red crest on a symmetric ±limit (mm),
// grey where a node was not measured. Used by the Record page (the live surface) and the Review page (playback).
export function etaColour(v, limit) {
  if (typeof v !== "number" || !isFinite(v)) return "#9aa3ad";
  const t = Math.max(-1, Math.min(1, v / Math.max(limit, 1e-9)));  // −1 … 1
  const k = Math.round(255 * (1 - Math.abs(t)));
  return t >= 0 ? `rgb(255,${k},${k})` : `rgb(${k},${k},255)`;
}

// grid: rows of numbers (mm) or null; row 0 is the most negative y, drawn at the bottom. Returns the cell count.
export function drawSurfaceMap(canvas, grid, limit) {
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!grid || !grid.length || !grid[0].length) return 0;
  const rows = grid.length, cols = grid[0].length, w = canvas.width / cols, h = canvas.height / rows;
  for (let r = 0; r < rows; r++) {
    const top = canvas.height - (r + 1) * h;
    for (let c = 0; c < cols; c++) {
      g.fillStyle = etaColour(grid[r][c], limit);
      g.fillRect(Math.floor(c * w), Math.floor(top), Math.ceil(w) + 1, Math.ceil(h) + 1);
    }
  }
  return rows * cols;
}
