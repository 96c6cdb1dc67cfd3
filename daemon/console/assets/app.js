// The exoteach console's page: plain JavaScript, no library, no build step.
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const WINDOW_S = 10;
  const SILENCE_MS = 2000;
  const COLORS = ["#2563eb", "#dc2626", "#059669", "#d97706", "#7c3aed", "#0891b2", "#db2777", "#4b5563"];
  const trace = [];
  let frames = 0;
  let lastFrame = performance.now();
  let shownSkills = "";
  let jointNames = [];
  // Each joint's lowest and highest q received since the last mark (read by the browser test:
  // in lockstep the 10 s window of the plot may pass in a fraction of a second).
  let extremes = [];
  let drawPending = false;
  let source = null;

  // ---- calls ----
  async function call(path, body) {
    const options = { method: "POST", headers: {}, credentials: "same-origin" };
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
    let response;
    try {
      response = await fetch(path, options);
    } catch (error) {
      gone("the gateway does not answer");
      throw new Error("the gateway does not answer");
    }
    const answer = await response.json().catch(() => ({}));
    if (response.status === 401) showLogin();
    if (!response.ok) {
      throw new Error(`${answer.error || response.status}: ${answer.reason || response.statusText}`);
    }
    return answer;
  }

  function say(text, error) {
    const message = $("message");
    message.textContent = text;
    message.className = error ? "message error" : "message";
  }

  async function act(path, body, what) {
    try {
      const answer = await call(path, body);
      say(`${what}: mode ${answer.mode}${answer.reason ? " — " + answer.reason : ""}`);
    } catch (error) {
      say(`${what} refused — ${error.message}`, true);
    }
  }

  let stopPressed = 0;

  function stop() {
    stopPressed = Date.now();
    act("/api/stop", undefined, "STOP");
  }

  function chosenSkill() {
    return $("skill-select").value;
  }

  // ---- login ----
  function showLogin() {
    $("login").hidden = false;
    $("login-token").focus();
  }

  async function login(event) {
    event.preventDefault();
    try {
      await call("/api/login", { token: $("login-token").value });
      $("login").hidden = true;
      $("login-error").textContent = "";
      connect();
    } catch (error) {
      $("login-error").textContent = error.message;
    }
  }

  // ---- the stream ----
  function connect() {
    if (source) source.close();
    source = new EventSource("/api/stream");
    source.onmessage = (event) => {
      lastFrame = performance.now();
      frames += 1;
      onFrame(JSON.parse(event.data));
    };
    source.onerror = async () => {
      if (source.readyState !== EventSource.CLOSED) return; // it retries by itself
      try {
        const probe = await fetch("/api/status", { credentials: "same-origin" });
        if (probe.status === 401) {
          showLogin();
          return;
        }
      } catch (error) {
        gone("the gateway does not answer");
      }
      setTimeout(connect, 1000);
    };
  }

  function gone(why) {
    const connection = $("connection");
    connection.dataset.state = "gone";
    connection.textContent = why;
    banner(`Not connected: ${why}. The figures below are stale.`);
    $("mode").textContent = "unknown";
    $("mode").dataset.mode = "unknown";
  }

  function banner(text) {
    const element = $("banner");
    element.hidden = !text;
    element.textContent = text || "";
  }

  function onFrame(frame) {
    if (!frame.daemon) {
      gone(`the daemon is gone (${frame.reason || "no status"})`);
      return;
    }
    const connection = $("connection");
    connection.dataset.state = "live";
    connection.textContent = frame.lost ? `live (${frame.lost} samples skipped)` : "live";
    jointNames = frame.joints || [];
    showStatus(frame.status);
    for (const sample of frame.tracking) {
      const last = trace[trace.length - 1];
      if (last && sample.t < last.t) trace.length = 0; // a new plant: time starts over
      trace.push(sample);
      sample.q.forEach((q, j) => {
        const seen = extremes[j] || [q, q];
        extremes[j] = [Math.min(seen[0], q), Math.max(seen[1], q)];
      });
    }
    const newest = trace.length ? trace[trace.length - 1].t : 0;
    while (trace.length && trace[0].t < newest - WINDOW_S) trace.shift();
    if (!drawPending) {
      drawPending = true;
      requestAnimationFrame(draw);
    }
  }

  const us = (ns) => (ns / 1000).toFixed(1);

  function showStatus(status) {
    const mode = $("mode");
    mode.textContent = status.mode;
    mode.dataset.mode = status.mode;
    $("fault").textContent = status.fault
      ? `${status.fault}${status.fault_rule ? " (" + status.fault_rule + ")" : ""}`
      : "none";
    banner(status.mode === "fault" ? `FAULT: ${status.fault} — press Reset fault when it is safe` : "");
    $("ready").textContent = status.ready ? "ready" : "not ready";
    $("sched").textContent = status.rt ? `${status.sched} (realtime)` : status.sched;
    $("clock").textContent = status.clock;
    $("cycles").textContent = status.cycles;
    $("overruns").textContent = status.overruns;
    const l = status.lateness_ns;
    $("lateness").textContent = `${us(l.median)} / ${us(l.p99)} / ${us(l.max)} µs`;
    $("active-skill").textContent = status.active_skill || "–";
    $("training-state").textContent = status.training.state;
    $("training-skill").textContent = status.training.skill;
    $("train-progress").value = status.training.state === "done" ? 1 : status.training.progress;
    showSkills(status.skills);
  }

  function showSkills(skills) {
    const key = JSON.stringify(skills);
    if (key === shownSkills) return;
    shownSkills = key;
    const body = $("skills");
    body.replaceChildren();
    const select = $("skill-select");
    const chosen = select.value;
    select.replaceChildren();
    for (const skill of skills) {
      const row = document.createElement("tr");
      row.dataset.skill = skill.name;
      const cell = (text) => {
        const td = document.createElement("td");
        td.textContent = text;
        row.append(td);
        return td;
      };
      cell(skill.name);
      cell(String(skill.demos)).className = "demos";
      cell(skill.trained ? "yes" : "no").className = "trained";
      cell(skill.trained ? `${skill.duration_s.toFixed(2)} s` : "–");
      const took = skill.training_s == null ? "unknown" : `${skill.training_s.toFixed(2)} s`;
      cell(skill.trained ? took : "–").className = "training";
      const actions = cell("");
      if (skill.trained) {
        const link = document.createElement("a");
        link.href = `/api/skills/${encodeURIComponent(skill.name)}`;
        link.download = `${skill.name}.toml`;
        link.textContent = "download";
        actions.append(link);
      }
      body.append(row);
      const option = document.createElement("option");
      option.value = option.textContent = skill.name;
      select.append(option);
    }
    if (skills.some((s) => s.name === chosen)) select.value = chosen;
  }

  // ---- the plot ----
  // Joint j's name: the daemon's, or its number when the gateway does not know the names.
  const jointName = (j) => jointNames[j] || `joint ${j + 1}`;

  function canvases(joints) {
    const plots = $("plots");
    const names = Array.from({ length: joints }, (_, j) => jointName(j));
    const key = JSON.stringify(names);
    if (plots.dataset.names === key) return plots.querySelectorAll("canvas");
    plots.dataset.names = key;
    plots.replaceChildren();
    for (let j = 0; j <= joints; j += 1) {
      const figure = document.createElement("figure");
      const caption = document.createElement("figcaption");
      if (j < joints) {
        caption.textContent = `${names[j]}: q and q* (rad)`;
      } else {
        caption.textContent = "tracking error q* − q (deg): ";
        names.forEach((name, k) => {
          const legend = document.createElement("span");
          legend.className = "key";
          legend.style.color = COLORS[k % COLORS.length];
          legend.textContent = name;
          caption.append(legend);
        });
      }
      const canvas = document.createElement("canvas");
      canvas.id = j < joints ? `plot-${j}` : "plot-error";
      figure.append(caption, canvas);
      plots.append(figure);
    }
    return plots.querySelectorAll("canvas");
  }

  function line(ctx, points, x, y, color, dashed) {
    ctx.strokeStyle = color;
    ctx.setLineDash(dashed ? [6, 4] : []);
    ctx.beginPath();
    points.forEach((p, k) => (k ? ctx.lineTo(x(p[0]), y(p[1])) : ctx.moveTo(x(p[0]), y(p[1]))));
    ctx.stroke();
  }

  function panel(canvas, series, symmetric) {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, width, height);
    const values = series.flatMap((s) => s.points.map((p) => p[1]));
    let lo = Math.min(...values);
    let hi = Math.max(...values);
    if (symmetric) {
      hi = Math.max(Math.abs(lo), Math.abs(hi), 0.05);
      lo = -hi;
    }
    if (hi - lo < 1e-3) {
      lo -= 0.05;
      hi += 0.05;
    }
    const newest = trace[trace.length - 1].t;
    const x = (t) => ((t - (newest - WINDOW_S)) / WINDOW_S) * width;
    const y = (v) => height - ((v - lo) / (hi - lo)) * (height - 8) - 4;
    ctx.lineWidth = 2 * ratio;
    ctx.fillStyle = "#6b7280";
    ctx.font = `${11 * ratio}px sans-serif`;
    ctx.fillText(hi.toFixed(2), 4, 12 * ratio);
    ctx.fillText(lo.toFixed(2), 4, height - 4);
    for (const s of series) line(ctx, s.points, x, y, s.color, s.dashed);
  }

  function draw() {
    drawPending = false;
    if (!trace.length) return;
    const joints = trace[trace.length - 1].q.length;
    const all = canvases(joints);
    const errors = [];
    for (let j = 0; j < joints; j += 1) {
      const q = trace.map((s) => [s.t, s.q[j]]);
      const qDes = trace.map((s) => [s.t, s.q_des[j]]);
      panel(all[j], [
        { points: q, color: COLORS[j % COLORS.length] },
        { points: qDes, color: "#111827", dashed: true },
      ]);
      errors.push({
        points: trace.map((s) => [s.t, ((s.q_des[j] - s.q[j]) * 180) / Math.PI]),
        color: COLORS[j % COLORS.length],
      });
    }
    panel(all[joints], errors, true);
  }

  // ---- uploads ----
  async function upload(files) {
    const skill = $("upload-skill").value.trim() || chosenSkill() || "";
    for (const file of files) {
      const item = document.createElement("li");
      item.textContent = `${file.name}: uploading to ${skill}…`;
      $("upload-results").prepend(item);
      try {
        const response = await fetch(`/api/skills/${encodeURIComponent(skill)}/demos`, {
          method: "POST",
          headers: { "Content-Type": "text/csv" },
          credentials: "same-origin",
          body: file,
        });
        const answer = await response.json().catch(() => ({}));
        if (response.status === 401) showLogin();
        if (response.ok) {
          item.className = "stored";
          item.textContent = `${file.name}: stored as a demonstration of ${skill} (${answer.samples} samples) — ${answer.stored}`;
        } else {
          item.className = "refused";
          item.textContent = `${file.name}: refused — ${answer.error || response.status}: ${answer.reason || ""}`;
        }
      } catch (error) {
        item.className = "refused";
        item.textContent = `${file.name}: the gateway does not answer`;
      }
    }
  }

  // ---- wiring ----
  function wire() {
    $("stop").addEventListener("click", stop);
    document.addEventListener("keydown", (event) => {
      if (event.key === "Escape" || event.key === " ") {
        event.preventDefault();
        if (!event.repeat) stop();
      }
    });
    // A focused button would also take the space bar as a click.
    document.addEventListener("keyup", (event) => {
      if (event.key === " ") event.preventDefault();
    });
    $("hold").addEventListener("click", () => act("/api/hold", undefined, "Hold"));
    $("reset").addEventListener("click", () => act("/api/reset", undefined, "Reset"));
    $("teach").addEventListener("click", () =>
      act("/api/teach", { skill: $("teach-skill").value.trim() }, "Teach"));
    $("teach-stop").addEventListener("click", () => act("/api/teach-stop", undefined, "Stop teaching"));
    $("train").addEventListener("click", () => act("/api/train", { skill: chosenSkill() }, "Train"));
    $("speed").addEventListener("input", () => {
      $("speed-value").textContent = Number($("speed").value).toFixed(2);
    });
    $("play").addEventListener("click", () =>
      act("/api/play", { skill: chosenSkill(), speed: Number($("speed").value) }, "Play"));
    $("login-form").addEventListener("submit", login);
    $("upload-file").addEventListener("change", (event) => {
      upload([...event.target.files]);
      event.target.value = "";
    });
    const drop = $("drop");
    drop.addEventListener("dragover", (event) => {
      event.preventDefault();
      drop.classList.add("over");
    });
    drop.addEventListener("dragleave", () => drop.classList.remove("over"));
    drop.addEventListener("drop", (event) => {
      event.preventDefault();
      drop.classList.remove("over");
      upload([...event.dataTransfer.files]);
    });
    setInterval(() => {
      if (performance.now() - lastFrame > SILENCE_MS) gone("no news from the gateway for 2 s");
    }, 500);
    window.addEventListener("resize", () => requestAnimationFrame(draw));
    connect();
  }

  // What the browser test reads: each joint's [lowest, highest] q received since `mark()`, the
  // frames received and when STOP was last pressed (ms since the epoch).
  window.exoteachConsole = {
    extremes: () => extremes.map((e) => e.slice()),
    mark: () => {
      extremes = [];
    },
    frames: () => frames,
    stopPressed: () => stopPressed,
  };
  wire();
})();
