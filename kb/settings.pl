:- module(kb_settings,
          [ kb_setting/2            % +Name, -Value
          ]).
:- use_module(library(settings), [setting/4, setting/2]).

% Settings are fixed once loaded (nothing sets them): each is looked up
% in library(settings) once, and kept here (that lookup costs as much as a
% sensor rule, and the monitor reads a dozen settings at every look).
:- dynamic setting_value/2.

/** <module> Named tolerances and limits of the knowledge base

Every number the reasoning depends on is declared here once, with why it
has its value. Rules refer to them by name, for example
`dist(Frame1, Frame2) < small_arm_error` (see kb_world:value/2).

    ?- kb_setting(arm_position_tolerance, T).
    T = 0.004.

Lengths are in metres.
*/

% Comparing models.
:- setting(arm_position_tolerance, float, 0.004,
           'The arm is at a frame when within this. A simulated arm under position control settles within about 1 mm; 4 mm still catches a real offset of 5 mm or more.').
:- setting(hand_opening_tolerance, float, 0.004,
           'Gripper widths closer than this are the same opening (finger pads compress, the width sensor reads to 0.1 mm).').
:- setting(stall_margin, float, 0.003,
           'Fingers stopped this far short of their target are blocked by something: an object is between them.').
:- setting(finger_jam_margin, float, 0.025,
           'How far the fingers may stop from where they were driven and still be stopped by a part in the hand: one bigger than declared by part_size_tolerance, squeezed (the hand drives 1 cm past a part), with stall_margin to spare. Farther, they do not move as commanded (fingers_jammed).').
:- setting(feeder_slot_tolerance, float, 0.01,
           'A position within this of a feeder slot is that slot; a part seen within this of a place is at that place.').
:- setting(part_search_radius, float, 0.06,
           'How far (horizontally) from where a part was expected the part sensor looks for it.').
:- setting(part_place_tolerance, float, 0.01,
           'A part is where it was put when the camera sees it this near (across). A part let go at most half of fixture_tolerance off a fixture centre and found within this of where it was let go is on the fixture by the ground truth too. Parts land within about 5 mm of where they are let go.').
:- setting(fixture_tolerance, float, 0.02,
           'The ground truth of a run: a part rests on a fixture when its centre is this near the fixture centre (across), upright, on its top. A program means to fill a fixture when it lets a part go within half of this across (kb_verdict:meant/2).').
:- setting(part_size_tolerance, float, 0.012,
           'Parts may differ from their declared size by this much and still be the part (the paper: "a minimal variation in size").').

% The cell.
:- setting(max_parts, nonneg, 40,
           'Parts in the cell at most, all feeders together: the physics takes time with every pair of parts that touch, and a program handles a few.').
:- setting(max_feeder_count, nonneg, 20,
           'Parts one feeder holds at most: a row of 20 at a pitch of 5 cm is a metre long, the width of the table.').

% The language.
:- setting(max_instruction_words, nonneg, 12,
           'Words (keywords and slots) an instruction is written in at most: MOVE ARM TO frame DIRECTLY is five.').
:- setting(max_compound_steps, nonneg, 200,
           'Steps an instruction made of others gives at most (grab_object gives 6): each is carried out and monitored as an instruction of its own.').
:- setting(max_instruction_arity, nonneg, 8,
           'Arguments an instruction has at most (each filled by a slot of its words).').

% Recovery rules (the paper''s "Dist(Arm, Frame2) < 5").
:- setting(small_arm_error, float, 0.02,
           'Below this, an arm that missed its frame is corrected by a straight (DIRECTLY) move; above it, by a full move.').

% Motions that recovery actions make.
:- setting(grasp_clearance, float, 0.025,
           'The hand opens this much wider than a part before it goes down to grasp it.').
:- setting(safe_height, float, 0.12,
           'Above this height (the table top is 0) the hand clears every part on the table.').
:- setting(approach_height, float, 0.12,
           'Height above a part from which the hand goes straight down to grasp it.').

:- setting(part_upright_tilt, float, 15.0,
           'A part tilted more than this (degrees) has fallen over: the part sensor does not offer it for grasping.').

% Limits on every call into the knowledge base (rules from users may loop).
:- setting(max_inferences_per_call, nonneg, 5000000,
           'A monitoring decision takes a few thousand inferences; five million means a rule that loops.').
:- setting(max_inferences_per_rule, nonneg, 1000,
           'Added to max_inferences_per_call for each rule in the knowledge base: adding rules, or reading the sensors through all of them, goes through every rule once (a few hundred inferences each).').
:- setting(max_seconds_per_call, float, 2.0,
           'Wall time one call into the knowledge base may take (a monitored run calls it at instruction ends and when a watched fact changes).').
:- setting(max_seconds_per_rule_change, float, 30.0,
           'Wall time a worker may take to apply a rule change the service has checked (within max_seconds_per_call, on a less busy core): a worker without it would run programs that need it and fail them.').
:- setting(max_stack_bytes_per_call, nonneg, 134217728,
           'Prolog stacks one call may use (per thread, 128 MB): the models of a run take a few kB; copying, comparing or collecting this much is one step of at most about 0.3 s (the margin of max_seconds_per_call).').
:- setting(max_integer_bytes, nonneg, 4096,
           'Largest integer arithmetic may build (about 10,000 digits): 7**(10**9) would take the machine for minutes in one step.').
:- setting(max_list_length, nonneg, 100000,
           'Longest list length/2, numlist/3 or the sorting predicates handle in one step (10,000 rules make lists of 10,000).').
:- setting(max_text_length, nonneg, 4096,
           'Most characters the texts of one step of a text word hold together: a search in a text takes time in the product of two lengths, 4 Ki by 4 Ki is a few ms.').
:- setting(max_text_per_call, nonneg, 16777216,
           'Characters of atoms and strings the text words may make in one call (atoms live outside the stacks): 16 Mi.').
:- setting(max_sort_size, nonneg, 2000000,
           'Nodes and characters the list sorting predicates may compare (shared parts counted each time): a sort of this much takes well under 0.1 s.').
:- setting(max_fact_chars, nonneg, 2000,
           'Characters of a fact as text at most; longer texts in it print cut short with ... (a model and an answer stay small to send and store).').
:- setting(max_facts_per_rule, nonneg, 500,
           'Facts one sensor rule may conclude from one reading (a model is a few dozen facts).').
:- setting(max_facts_per_model, nonneg, 2000,
           'Facts a model may hold at most (the largest cell, 40 parts, makes about 150).').
:- setting(max_model_size, nonneg, 65536,
           'Text the rules users added may conclude in one reading of the sensors, all their facts together (a node of a term counts one, a text its length): a model of the built-in rules is about 2 Ki; this bounds what every run stores of its models at each key moment.').
:- setting(max_inferences_per_look, nonneg, 500000,
           'Inferences one look at the sensors (an interpretation, or a look that makes the per-step guards) may take: the built-in rules take about 2,000; a look past this names the rule that made monitoring too slow.').
:- setting(max_inferences_per_look_rule, nonneg, 150,
           'Added to max_inferences_per_look for each sensor rule in force: applying one that reads the readings there are takes about 100 inferences, whether it concludes anything or not; with many, a look may go through many.').
:- setting(max_inferences_per_check_step, nonneg, 1000,
           'Inferences following a program before it runs may take for each of its instructions, besides max_inferences_per_look (each takes about 200): a rule that makes it costlier leaves the steps unchecked, and costs no one more than this.').
:- setting(max_seconds_per_look, float, 0.25,
           'Wall time one look at the sensors may take (it takes about 0.5 ms): the backstop of max_inferences_per_look, for costs that are not inferences.').
:- setting(max_seconds_per_look_rule, float, 0.0001,
           'Added to max_seconds_per_look for each sensor rule in force (applying one takes about 15 us).').
:- setting(run_inference_allowance, nonneg, 10000000,
           'Inferences every run may spend in the knowledge base, besides max_inferences_per_run_second, and max_inferences_per_look_rule for each sensor rule each of its full interpretations went through (not the per-step looks of a watch): a plain run of the example spends about 100,000.').
:- setting(max_inferences_per_run_second, nonneg, 1000000,
           'Inferences a run may spend in the knowledge base for each second of simulated time (runs spend 10,000 to 20,000): past this and run_inference_allowance the run stops, naming the rules that took them. The same run again spends the same, but for a few inferences in a fresh worker: it stops where it stopped.').
:- setting(run_seconds_allowance, float, 10.0,
           'Wall time every run may spend in the knowledge base, besides max_knowledge_seconds_per_run_second, and max_seconds_per_look_rule for each sensor rule each of its full interpretations went through (many cheap rules make a run slower, never stop it, unless the guards cannot follow them at every physics step).').
:- setting(max_knowledge_seconds_per_run_second, float, 1.0,
           'Wall time a run may spend in the knowledge base for each second of simulated time (about 0.01 s): the backstop of max_inferences_per_run_second, for costs that are not inferences.').

:- setting(max_query_answers, nonneg, 50,
           'Answers a query returns at most.').
:- setting(max_query_answer_bytes, nonneg, 65536,
           'Characters of answer text a query returns at most, all answers together.').
:- setting(max_fact_depth, nonneg, 32,
           'Deepest term a fact prints in full; deeper parts print as ... (a rule may build terms of any depth, text must stay small).').

% Limits of the recovery search and of recovery at run time.
:- setting(max_guard_size, nonneg, 200,
           'Largest expressions (in operations, readings and numbers, shared parts counted as often as they occur) one per-step guard may compare (kb/watch.pl): a distance to a frame is 18; past this the per-step test stays in Prolog.').
:- setting(max_guard_inferences, nonneg, 200000,
           'Inferences the guards of one look may take (kb/watch.pl follows the rules again, clause by clause: a few thousand for the built-in ones); past this the per-step test stays in Prolog rather than the look being cut off.').
:- setting(max_added_clauses, nonneg, 200000,
           'Clauses users may add in all: every check of a new text looks over the knowledge base, and 200,000 keep it within max_seconds_per_call.').

:- setting(max_discovery_candidates, nonneg, 24,
           'Recovery rules kb/discovery.pl proposes for one halt, shortest first: each is then tried in physics on the trials it is to fix (bridge/campaigns/discover.py).').
:- setting(max_rules_explained, nonneg, 12,
           'Recovery rules a halt explains at most (why each does not apply): a reason a person reads.').

:- setting(max_recovery_depth, nonneg, 3,
           'How deep the recovery planner searches (kb/recovery.pl): a recovery action''s failed precondition pursued as a new goal, or a compound action inside another in a plan, goes one level deeper. Every level multiplies the rules tried, so it stays small; a program''s own compound instructions are bounded apart, by max_compound_depth.').
:- setting(max_recovery_attempts, nonneg, 4,
           'Recovery plans tried for one discrepancy before the run stops safely.').
:- setting(max_recoveries_per_run, nonneg, 8,
           'Discrepancies one run may recover from before it stops safely: a fault that comes back after every recovery must not loop for ever.').
:- setting(max_compound_depth, nonneg, 8,
           'How deep compound actions (instructions made of others) may nest when a run carries one out or follows the program ahead (kb/compound.pl): an instruction fewer than this many compound actions down is reached; past it, one expands to nothing. An expansion searches nothing (one definition at each level), so it may go deeper than the planner''s search, max_recovery_depth.').
:- setting(max_plan_steps, nonneg, 40,
           'A recovery plan longer than this is refused (a rule that expands without end).').

% Limits of the rule book (kb/rulebase.pl, kb/sandbox.pl).
:- setting(rule_change_calls, nonneg, 10,
           'A worker applying a rule change the service has checked (kb_sandbox budget apply) may take the inferences of this many calls (max_inferences_per_call and max_inferences_per_rule): the service checked it within one, and a worker refusing a change the service accepted would run programs that need it and fail them.').

%!  kb_setting(+Name:atom, -Value) is det.
%
%   The value of the named setting.
%
%   @error existence_error(setting, Name) if there is no such setting.
kb_setting(Name, Value) :-
    (   setting_value(Name, V)
    ->  Value = V
    ;   setting(kb_settings:Name, V),
        assertz(setting_value(Name, V)),
        Value = V
    ).

