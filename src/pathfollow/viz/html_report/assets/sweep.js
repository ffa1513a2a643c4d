(function () {
  const DATA = JSON.parse(document.getElementById('sweep-data').textContent);
  const detail = document.getElementById('detail');
  const plot = document.getElementById('detail-plot');
  function fmt(v) {
    if (v === null || v === undefined) return '–';
    if (typeof v === 'number') {
      return Number.isInteger(v) ? String(v) : String(Number(v.toPrecision(4)));
    }
    if (Array.isArray(v)) return '[' + v.map(fmt).join(', ') + ']';
    return String(v);
  }
  function esc(s) {
    const named = {'&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;'};
    return String(s).replace(/[&<>"]/g, c => named[c]);
  }
  function show(i) {
    const row = DATA.rows[i];
    if (!row) return;
    document.querySelectorAll('#variants tbody tr').forEach(
      tr => tr.classList.toggle('selected', Number(tr.dataset.row) === i));
    let h = '<h3>variant ' + esc(row.variant) + ' <span class="status" style="color:' +
      (DATA.colors[row.status] || '#333') + '">' + esc(row.status) + '</span></h3>';
    h += '<table class="num"><tbody>';
    for (const k of DATA.detail_columns) {
      if (k in row) h += '<tr><td>' + esc(k) + '</td><td>' + esc(fmt(row[k])) + '</td></tr>';
    }
    h += '</tbody></table>';
    const tr = DATA.trajectories[row.variant];
    if (!tr) h += '<p class="sub">No trajectory saved for this variant ' +
      '(pathfollow sweep --save trajectories).</p>';
    detail.innerHTML = h;
    if (!tr) { Plotly.purge(plot); plot.style.display = 'none'; return; }
    plot.style.display = 'block';
    const traces = [{x: tr.t, y: tr.err, mode: 'lines', name: '|d − d_d|', xaxis: 'x',
                     yaxis: 'y', line: {width: 1.3}}];
    tr.u.forEach((u, j) => traces.push({x: tr.t, y: u, mode: 'lines', xaxis: 'x2', yaxis: 'y2',
      name: DATA.inputs[j] + (DATA.units[j] ? ' (' + DATA.units[j] + ')' : ''),
      line: {width: 1.1}}));
    Plotly.react(plot, traces, {
      height: 520, margin: {l: 70, r: 20, t: 30, b: 50}, hovermode: 'x',
      title: {text: 'variant ' + row.variant + ' (' + tr.t.length + ' samples)',
              font: {size: 13}},
      xaxis: {anchor: 'y', domain: [0, 1], matches: 'x2', showticklabels: false},
      yaxis: {domain: [0.56, 1], type: 'log', title: {text: 'path error (m)'},
              exponentformat: 'power'},
      xaxis2: {anchor: 'y2', domain: [0, 1], title: {text: 't (s)'}},
      yaxis2: {domain: [0, 0.46], title: {text: 'inputs'}},
    }, {displaylogo: false, responsive: true});
  }
  const scatter = document.getElementById('sweep-scatter');
  scatter.on('plotly_click', ev => { if (ev.points.length) show(ev.points[0].customdata); });
  document.querySelectorAll('#variants tbody tr').forEach(
    tr => tr.addEventListener('click', () => show(Number(tr.dataset.row))));
  window.pathfollowShowVariant = show;
})();
