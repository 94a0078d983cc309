;; The electromechanical assembly domain (thesis sections 5.3 and 5.6.1, Table 5.2).
;; Types and predicates are those of the knowledge cell (knowledge_cell.xsd and
;; electromechanical_predicates.xml); load_domain() checks that they agree.
;; Durations are nominal seconds; the executor runs the behavior tree of each action
;; (electromechanical_trees.xml) for as long as it takes. The arm's mutual exclusion comes from the tool
;; predicates (one tool attached, one object held); detect_keypoints only needs the camera.
(define (domain electromechanical)
  (:requirements :strips :typing :durative-actions)
  (:types
    solid_object gripper_function - object
    electrical_connector tool fastener module tool_rack location robot - solid_object
    gripper - tool
    port - location)
  (:constants grasp drive suction - gripper_function)
  (:predicates
    (uninitialized ?r - robot)
    (initialized ?r - robot)
    (hand_free ?r - robot)
    (attached ?r - robot ?t - tool)
    (tool_in_rack ?t - tool ?k - tool_rack)
    (gripper_type ?g - gripper ?f - gripper_function)
    (tool_empty ?t - tool)
    (holding ?t - tool ?o - solid_object)
    (located ?o - solid_object ?l - location)
    (location_free ?l - location)
    (fastened ?m - module ?l - location)
    (free ?o - solid_object)
    (install_site ?l - location)
    (plugged ?c - electrical_connector ?p - port)
    (port_free ?p - port)
    (port_of ?p - port ?m - module)
    (mates ?c - electrical_connector ?p - port)
    (keypoints_known ?o - solid_object))
  (:durative-action init_robot
    :parameters (?r - robot)
    :duration (= ?duration 5)
    :condition (at start (uninitialized ?r))
    :effect (and (at start (not (uninitialized ?r))) (at end (initialized ?r))))
  (:durative-action attach_end_effector
    :parameters (?r - robot ?t - tool ?k - tool_rack)
    :duration (= ?duration 20)
    :condition (and (at start (initialized ?r)) (at start (hand_free ?r)) (at start (tool_in_rack ?t ?k)))
    :effect (and (at start (not (hand_free ?r))) (at start (not (tool_in_rack ?t ?k)))
                 (at end (attached ?r ?t))))
  (:durative-action detach_end_effector
    :parameters (?r - robot ?t - tool ?k - tool_rack)
    :duration (= ?duration 20)
    :condition (and (at start (attached ?r ?t)) (at start (tool_empty ?t)))
    :effect (and (at start (not (attached ?r ?t)))
                 (at end (hand_free ?r)) (at end (tool_in_rack ?t ?k))))
  (:durative-action unfasten
    :parameters (?r - robot ?d - gripper ?m - module ?l - location)
    :duration (= ?duration 30)
    :condition (and (at start (attached ?r ?d)) (at start (gripper_type ?d drive))
                    (at start (fastened ?m ?l)) (over all (located ?m ?l)) (over all (attached ?r ?d)))
    :effect (and (at end (not (fastened ?m ?l))) (at end (free ?m))))
  (:durative-action fasten
    :parameters (?r - robot ?d - gripper ?m - module ?l - location)
    :duration (= ?duration 30)
    :condition (and (at start (attached ?r ?d)) (at start (gripper_type ?d drive))
                    (at start (free ?m)) (over all (located ?m ?l)) (over all (attached ?r ?d)))
    :effect (and (at start (not (free ?m))) (at end (fastened ?m ?l))))
  (:durative-action pick
    :parameters (?r - robot ?g - gripper ?o - solid_object ?l - location)
    :duration (= ?duration 15)
    :condition (and (at start (attached ?r ?g)) (at start (gripper_type ?g grasp))
                    (at start (tool_empty ?g)) (at start (located ?o ?l)) (at start (free ?o))
                    (over all (attached ?r ?g)))
    :effect (and (at start (not (tool_empty ?g))) (at end (not (located ?o ?l)))
                 (at end (location_free ?l)) (at end (holding ?g ?o))))
  (:durative-action place
    :parameters (?r - robot ?g - gripper ?o - solid_object ?l - location)
    :duration (= ?duration 15)
    :condition (and (at start (attached ?r ?g)) (at start (holding ?g ?o))
                    (at start (location_free ?l)) (over all (attached ?r ?g)))
    :effect (and (at start (not (location_free ?l))) (at end (not (holding ?g ?o)))
                 (at end (located ?o ?l)) (at end (tool_empty ?g)) (at end (not (keypoints_known ?o)))))
  (:durative-action detect_keypoints
    :parameters (?r - robot ?o - solid_object)
    :duration (= ?duration 3)
    :condition (at start (initialized ?r))
    :effect (at end (keypoints_known ?o)))
  (:durative-action unplug
    :parameters (?r - robot ?g - gripper ?c - electrical_connector ?p - port)
    :duration (= ?duration 25)
    :condition (and (at start (attached ?r ?g)) (at start (gripper_type ?g grasp))
                    (at start (tool_empty ?g)) (at start (plugged ?c ?p))
                    (at start (keypoints_known ?c)) (over all (attached ?r ?g)))
    :effect (and (at start (not (tool_empty ?g))) (at end (not (plugged ?c ?p)))
                 (at end (port_free ?p)) (at end (holding ?g ?c)) (at end (not (keypoints_known ?c)))))
  (:durative-action insert
    :parameters (?r - robot ?g - gripper ?c - electrical_connector ?p - port ?m - module ?l - location)
    :duration (= ?duration 25)
    :condition (and (at start (attached ?r ?g)) (at start (holding ?g ?c)) (at start (port_free ?p))
                    (at start (port_of ?p ?m)) (at start (mates ?c ?p)) (at start (keypoints_known ?m))
                    (over all (fastened ?m ?l)) (over all (install_site ?l)) (over all (attached ?r ?g)))
    :effect (and (at start (not (port_free ?p))) (at end (not (holding ?g ?c)))
                 (at end (plugged ?c ?p)) (at end (tool_empty ?g))))
)
