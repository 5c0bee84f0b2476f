//! The scenes an evaluation's workers share: a worker that needs a scene another worker holds
//! gets the same `Arc<Scene>` instead of a second copy (on an HM3D scene several hundred MB a
//! worker). Each scene lives as long as some worker holds it: the cache keeps only weak
//! references, so a scene every worker has moved past is freed. Two workers asking for one
//! scene at once load it once (the second waits); different scenes load in parallel.

use panonav_sim::Scene;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, Weak};

/// A scene by its file and up axis.
type Key = (PathBuf, bool);

#[derive(Default)]
pub(crate) struct SceneCache {
    slots: Mutex<HashMap<Key, Arc<Mutex<Weak<Scene>>>>>,
}

impl SceneCache {
    /// The scene at `path` (read Z-up with `z_up`): the copy a worker holds, or `load`'s.
    pub(crate) fn get<E>(
        &self,
        path: &Path,
        z_up: bool,
        load: impl FnOnce() -> Result<Arc<Scene>, E>,
    ) -> Result<Arc<Scene>, E> {
        let slot = {
            let mut slots = self.slots.lock().unwrap_or_else(|e| e.into_inner());
            slots.entry((path.to_path_buf(), z_up)).or_default().clone()
        };
        // held while loading: a second worker on this scene waits for the first one's copy
        let mut held = slot.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(scene) = held.upgrade() {
            return Ok(scene);
        }
        let scene = load()?;
        *held = Arc::downgrade(&scene);
        Ok(scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn a_held_scene_is_shared_and_a_released_one_loaded_again() {
        let cache = SceneCache::default();
        let loads = AtomicUsize::new(0);
        let load = || {
            loads.fetch_add(1, Ordering::SeqCst);
            Ok::<_, ()>(Arc::new(Scene::default()))
        };
        let p = Path::new("a.glb");
        let a = cache.get(p, false, load).unwrap();
        let b = cache.get(p, false, load).unwrap();
        assert!(Arc::ptr_eq(&a, &b), "the same copy");
        assert_eq!(loads.load(Ordering::SeqCst), 1);
        // another up axis is another scene
        let _c = cache.get(p, true, load).unwrap();
        assert_eq!(loads.load(Ordering::SeqCst), 2);
        // once no worker holds it, it is freed and loaded again when asked for
        drop((a, b));
        let _d = cache.get(p, false, load).unwrap();
        assert_eq!(loads.load(Ordering::SeqCst), 3);
        // a failed load is not remembered
        assert!(cache
            .get(Path::new("x.glb"), false, || Err::<Arc<Scene>, _>("no"))
            .is_err());
        let _e = cache.get(Path::new("x.glb"), false, load).unwrap();
        assert_eq!(loads.load(Ordering::SeqCst), 4);
    }

    #[test]
    fn workers_asking_at_once_load_a_scene_once() {
        let cache = SceneCache::default();
        let loads = AtomicUsize::new(0);
        let scenes: Vec<Arc<Scene>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|_| {
                    s.spawn(|| {
                        cache
                            .get(Path::new("a.glb"), false, || {
                                loads.fetch_add(1, Ordering::SeqCst);
                                std::thread::sleep(std::time::Duration::from_millis(50));
                                Ok::<_, ()>(Arc::new(Scene::default()))
                            })
                            .unwrap()
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(loads.load(Ordering::SeqCst), 1);
        assert!(scenes.iter().all(|s| Arc::ptr_eq(s, &scenes[0])));
    }
}
