// Minimal host for @foxglove/studio-base 1.48: in-memory app config + layout storage,
// remote-file data source, and our layout seeded as the only layout.
(async function () {
  const S = window; // UMD bundle put its exports on window
  const log = (...a) => console.log("[glue]", ...a);

  // ---- app configuration (in memory) ----
  const settings = new Map(Object.entries({
    "ui.open-dialog-startup": false,
    "hideSignInPrompt": true,
    "telemetry.telemetryEnabled": false,
    "telemetry.crashReportingEnabled": false,
    "updates.enabled": false,
    "colorScheme": "dark",
    "timezone": "UTC",
    "enableNewImagePanel": true,   // "Image" panel type (ThreeDeeRender image mode) is behind this flag in 1.48
    "launchPreference": "web",
  }));
  const listeners = new Map();
  const appConfiguration = {
    get: (k) => settings.get(k),
    set: async (k, v) => { settings.set(k, v); (listeners.get(k) || []).forEach((cb) => cb(v)); },
    addChangeListener: (k, cb) => { listeners.set(k, [...(listeners.get(k) || []), cb]); },
    removeChangeListener: (k, cb) => { listeners.set(k, (listeners.get(k) || []).filter((x) => x !== cb)); },
  };

  // ---- layout storage (in memory), seeded with our layout ----
  const params = new URLSearchParams(location.search);
  const layoutUrl = params.get("layoutUrl") || "/layout.json";
  const layoutData = await (await fetch(layoutUrl)).json();
  const LAYOUT_ID = params.get("layoutId") || "session-layout";
  const now = new Date().toISOString();
  const store = new Map(); // namespace -> Map(id -> layout)
  const ns = (n) => { if (!store.has(n)) store.set(n, new Map()); return store.get(n); };
  ns("local").set(LAYOUT_ID, {
    id: LAYOUT_ID, name: "session layout", permission: "CREATOR_WRITE",
    baseline: { data: layoutData, savedAt: now }, working: undefined, syncInfo: undefined,
  });
  const clone = (x) => (x == undefined ? x : JSON.parse(JSON.stringify(x)));
  const layoutStorage = {
    list: async (n) => [...ns(n).values()].map(clone),
    get: async (n, id) => clone(ns(n).get(id)),
    put: async (n, layout) => { ns(n).set(layout.id, clone(layout)); return clone(layout); },
    delete: async (n, id) => { ns(n).delete(id); },
    importLayouts: async () => {},
    migrateUnnamespacedLayouts: async () => {},
  };
  // remember the layout as the user's current one too
  localStorage.setItem("studio.profile-data", JSON.stringify({ currentLayoutId: LAYOUT_ID }));

  const dataSources = [new S.RemoteDataSourceFactory(), new S.McapLocalDataSourceFactory()];
  const extensionLoaders = [new S.IdbExtensionLoader("org"), new S.IdbExtensionLoader("local")];

  await S.initI18n();
  log("exports", Object.keys(S).filter((k) => /Factory|App|Loader|initI18n/.test(k)).join(","));
  const el = React.createElement(S.App, {
    deepLinks: [location.href],
    appConfiguration, dataSources, layoutStorage, extensionLoaders,
    enableLaunchPreferenceScreen: false,
    enableGlobalCss: true,
  });
  ReactDOM.render(el, document.getElementById("root"));
  log("rendered");
})().catch((e) => { console.error("[glue] failed", e); document.body.innerText = "glue failed: " + e.stack; });
